"""Design and simulation: each Python function against the CLI on the same model or input: the
controller file `flexid design --out` writes, the metrics `flexid design --simulate` prints, the
log `flexid simulate` writes."""

import re

import numpy as np
import pytest
import yaml

import flexid
from conftest import DATA, assert_close, run_cli

JOINT = DATA / "ist-joint-prbs-kp45.csv"
TASK = ("--yf", "-0.35", "--tf", "2.7")


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    d = tmp_path_factory.mktemp("models")
    nominal, armax = d / "nominal.yaml", d / "armax.yaml"
    run_cli("model", "--preset", "ist-rig", "--format", "yaml", "--out", nominal)
    run_cli("identify", "armax", JOINT, "--input", "joint_ref_rad", "--output", "tip_m",
            "--estimate", "0:3.5", "--validate", "3.5:5.1", "--out", armax)
    return {"nominal": nominal, "armax": armax}


def numbers_close(a, b, tol, where=""):
    """Two parsed YAML documents are the same, numbers to tol (relative)."""
    if isinstance(b, dict):
        assert isinstance(a, dict) and set(a) == set(b), where
        return max([numbers_close(a[k], b[k], tol, f"{where}.{k}") for k in b] or [0.0])
    if isinstance(b, list):
        assert isinstance(a, list) and len(a) == len(b), where
        return max([numbers_close(x, y, tol, where) for x, y in zip(a, b)] or [0.0])
    if isinstance(b, (int, float)) and not isinstance(b, bool):
        return assert_close(a, b, tol, where)
    assert a == b, where
    return 0.0


CASES = [
    # (name, kind, model, CLI arguments after the kind, Python options)
    ("inversion", "inversion", "nominal", TASK, dict(yf=-0.35, tf=2.7)),
    ("inversion-joint-armax", "inversion-joint", "armax", TASK + ("--joint-input",),
     dict(yf=-0.35, tf=2.7)),
    ("pf-imc", "pf-imc", "nominal", ("--yf", "-0.35", "--path", "smooth-step", "--wd", "7"),
     dict(yf=-0.35, path="smooth-step", wd=7)),
    ("pf-normal", "pf-normal", "nominal", TASK, dict(yf=-0.35, tf=2.7)),
]


@pytest.mark.parametrize("name,kind,model,args,options", CASES, ids=[c[0] for c in CASES])
def test_design_writes_the_controller_the_cli_writes(tmp_path, models, name, kind, model, args,
                                                     options):
    out = tmp_path / f"{name}.yaml"
    cli_kind = "inversion" if kind == "inversion-joint" else kind
    run_cli("design", cli_kind, "--model", models[model], *args, "--out", out)
    r = flexid.design(kind, models[model], options)
    cli_doc = yaml.safe_load(out.read_text())
    py_doc = yaml.safe_load(r.controller.to_yaml())
    worst = numbers_close(py_doc, cli_doc, 1e-9, name)
    print(f"{name}: worst relative difference to the CLI's controller file {worst:.3g}")
    assert r.controller.type == cli_doc["type"]
    saved = tmp_path / f"{name}-py.yaml"
    r.save(saved)
    assert saved.read_text() == out.read_text()
    # The convenience function of the kind is the same design.
    convenience = getattr(flexid, "design_" + kind.replace("-", "_"))
    assert convenience(models[model], **options).controller.to_yaml() == r.controller.to_yaml()


def cli_metrics(text):
    keys = {"max tracking error": "peak_error_m", "stationary error": "stationary_error_m",
            "residual vibration": "residual_vibration_m", "peak torque": "peak_torque_n_m",
            "L2 tracking error": "l2_error"}
    found = {}
    for line in text.splitlines():
        for label, key in keys.items():
            if line.startswith(label):
                found[key] = float(re.split(r"\s+", line[len(label):].strip())[0])
    assert set(found) == set(keys.values()), text
    return found


@pytest.mark.parametrize("kind,extra,options", [
    ("inversion", TASK, dict(yf=-0.35, tf=2.7)),
    ("pf-imc", ("--yf", "-0.35", "--wd", "7"), dict(yf=-0.35, wd=7)),
], ids=["inversion", "pf-imc"])
def test_simulate_closed_loop_gives_the_metrics_design_simulate_prints(models, kind, extra,
                                                                       options):
    text = run_cli("design", kind, "--model", models["nominal"], *extra, "--simulate",
                   "--duration", "4")
    expected = cli_metrics(text)
    r = flexid.simulate_closed_loop(flexid.design(kind, models["nominal"], options), duration=4)
    assert r.fault == ""
    for key, value in expected.items():
        # The CLI prints 4 significant digits (%.4g): half a unit of the fourth digit.
        assert getattr(r, key) == pytest.approx(value, rel=5.1e-4, abs=5e-12), key
    t = r.log["time_s"]
    assert abs(len(t) - 4000) <= 1 and t[1] - t[0] == pytest.approx(1e-3)
    if kind == "inversion":  # the motion ends at 2.7 s
        assert abs(r.log["tip_m"][-1] - (-0.35)) < 0.01


def test_simulate_writes_the_log_flexid_simulate_writes(tmp_path):
    args = dict(input="step:amplitude=-0.05,start=0.1", duration=0.3, ts=0.0005, seed=1)
    cli_out = tmp_path / "cli.csv"
    run_cli("simulate", "--preset", "ist-rig", "--input", args["input"], "--duration", "0.3",
            "--ts", "0.0005", "--seed", "1", "--out", cli_out, "--quiet")
    py_out = tmp_path / "py.csv"
    r = flexid.simulate(args["input"], args["duration"], py_out, ts=args["ts"], seed=args["seed"])
    assert r.samples == 601 and r.path == str(py_out)
    cli_log = flexid.read_log(cli_out)
    assert list(r.log) == list(cli_log)
    for name in cli_log:
        assert_close(r.log[name], cli_log[name], 1e-9, name)
    assert py_out.read_text() == cli_out.read_text()
    # The shipped identification log is this experiment; its first 0.3 s are these numbers.
    shipped = flexid.read_log(DATA / "ist-step-identification.csv")
    for name in ("torque_Nm", "joint_angle_rad", "tip_m"):
        assert_close(r.log[name], shipped[name][:601], 1e-9, name)
    # Without out: a temporary log, read back.
    tmp = flexid.simulate("zero", 0.01)
    assert tmp.path is None and tmp.samples == 11


def test_design_kinds_and_bad_options():
    assert flexid.controller_kinds() == ["inversion", "inversion-joint", "pf-imc", "pf-normal"]
    with pytest.raises(ValueError, match="unknown option 'speeed'"):
        flexid.design("pf-imc", options=dict(preset="ist-rig", speeed=2))
    with pytest.raises(ValueError, match="inversion needs --yf and --tf"):
        flexid.design_inversion(preset="ist-rig")
    with pytest.raises(ValueError, match="beyond the arm's reach"):
        flexid.design_inversion(preset="ist-rig", yf=1e6, tf=2)
    with pytest.raises(ValueError, match="inversion"):
        flexid.design("lqg", preset="ist-rig", yf=-0.35, tf=2.7)
    with pytest.raises(ValueError):
        flexid.simulate("nonsense:amplitude=1", 0.1)


def test_load_controller_runs_a_file_the_cli_wrote(tmp_path, models):
    out = tmp_path / "c.yaml"
    run_cli("design", "inversion", "--model", models["nominal"], *TASK, "--out", out)
    c = flexid.load_controller(out)
    d = flexid.design_inversion(models["nominal"], yf=-0.35, tf=2.7)
    a = flexid.simulate_closed_loop(c, duration=3, motion_end_s=2.7)
    b = flexid.simulate_closed_loop(d, duration=3)
    assert_close(a.log["tip_m"], b.log["tip_m"], 1e-9, "tip_m")
