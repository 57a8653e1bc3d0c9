#!/usr/bin/env python3
"""The pipeline's identify -> design -> simulate steps from Python (docs/python.md), on the
shipped datasets, cell by cell as in a notebook. `flexid pipeline` runs the same steps as
commands (stages greybox, armax-joint, design-greybox-inversion-torque,
design-armax-inversion-joint, and the runs on the simulated rig).

Run from a build with -DFLEXID_PYTHON=ON (scripts/setup.sh configures it):
    PYTHONPATH=build/python python3 docs/examples/pipeline.py [--out DIR]
ctest runs it (Python.ExamplePipelineScriptRuns) so that it keeps working.
"""

import argparse
import os
from pathlib import Path

import numpy as np

import flexid

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--data", default=Path(__file__).resolve().parents[2] / "datasets",
                    type=Path, help="the shipped datasets (default: this source tree's)")
parser.add_argument("--out", default=None, type=Path,
                    help="write the models and controllers here (default: nothing written)")
args = parser.parse_args()
data = args.data
if args.out:
    os.makedirs(args.out, exist_ok=True)

# %% The logs: columns as numpy arrays (read_log_frame gives a pandas DataFrame).
step = data / "ist-step-identification.csv"
joint = data / "ist-joint-prbs-kp45.csv"
log = flexid.read_log(step)
print(f"{step.name}: {len(log['time_s'])} samples, columns {', '.join(log)}")

# %% Identify: the grey-box M, C, K model on the torque step (stage "greybox") ...
gb = flexid.greybox(step)
print(f"greybox: {gb.structure}; fit {gb.fit.percent:.2f} % ({gb.fit.kind}, {gb.fit.data})")
poles = gb.details["poles"]
print("  poles [rad/s]:", ", ".join(f"{re:.4g}{im:+.4g}j" for re, im in poles))

# ... and the joint-loop ARMAX(6,6,4,1) on the joint-reference PRBS (stage "armax-joint").
armax = flexid.identify_armax(joint, orders=(6, 6, 4, 1), input="joint_ref_rad", output="tip_m",
                              estimate=(0, 3.5), validate=(3.5, 5.2))
print(f"armax: {armax.structure}, {armax.iterations} iterations, converged {armax.converged}, "
      f"cost {armax.cost:.6g}; validation fit {armax.fit.percent:.2f} %")
print(f"  identified under the joint loop kp = {armax.joint_loop['kp']:g} N m/rad, "
      f"kv = {armax.joint_loop['kv']:g} N m s/rad")

# %% Validate the grey-box model on the held-out validation step.
v = flexid.validate(gb.model, data / "ist-step-validation.csv")
print(f"greybox on ist-step-validation.csv: simulation fit {v.simulation.percent:.2f} % "
      f"({v.simulation.label})")

# %% Design: stable inversion from each model, the pipeline's task yf = -0.35 m in tf = 2.7 s.
task = dict(yf=-0.35, tf=2.7)
designs = {
    "greybox-inversion-torque": flexid.design_inversion(gb.model, **task),
    "armax-inversion-joint": flexid.design_inversion_joint(armax.model, **task),
}
for name, d in designs.items():
    print(f"design {name}: {d.controller.description}; plan condition number "
          f"{d.diagnostics['plan_condition_number']:.3g}")

# %% Simulate each controller on the nonlinear simulated rig (ist-rig) for 4 s.
results = {}
for name, d in designs.items():
    r = flexid.simulate_closed_loop(d, duration=4.0, preset="ist-rig")
    results[name] = r
    print(f"run {name}: peak error {r.peak_error_m:.4g} m, stationary error "
          f"{r.stationary_error_m:.4g} m, residual vibration {r.residual_vibration_m:.4g} m, "
          f"peak torque {r.peak_torque_n_m:.4g} N m"
          + (f" (stopped: {r.fault})" if r.fault else ""))

# %% Keep the results (files the commands read: flexid validate, design, rig run --controller).
if args.out:
    gb.save(args.out / "greybox.yaml", overwrite=True)
    armax.save(args.out / "armax-joint.yaml", overwrite=True)
    for name, d in designs.items():
        d.save(args.out / f"{name}.yaml", overwrite=True)
    print(f"wrote the models and controllers to {args.out}")

# The steps worked: each run reached the target within 2 cm and stayed finite.
for name, r in results.items():
    final = r.log["tip_m"][-1]
    assert not r.fault and np.isfinite(final) and abs(final - task["yf"]) < 0.02, (name, final)
