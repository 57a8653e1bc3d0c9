"""Identification and validation: each Python function against the CLI's model file (or
printed report) on the same shipped log, to 1e-9, and a property test on a numpy-simulated ARX
system."""

import numpy as np
import pytest

import flexid
from conftest import DATA, assert_close, run_cli

PRBS = DATA / "ist-prbs.csv"
JOINT = DATA / "ist-joint-prbs-kp45.csv"
STEP = DATA / "ist-step-identification.csv"

# Every number of the model file a fit writes: the polynomial, the estimate, the fit, the
# numeric details.
POLY_KEYS = ("a", "b", "c", "f")


def compare_fit_with_file(result, path, tol=1e-9):
    """The worst relative difference between a Python fit and the CLI's model file."""
    m = flexid.load_model(path)
    worst = 0.0
    assert result.kind == m.kind and result.structure == m.structure
    assert result.method == m.method
    assert result.inputs == m.inputs and result.outputs == m.outputs
    assert result.fit.kind == m.fit_kind and result.fit.data == m.fit_data
    assert result.warnings == m.warnings
    assert result.joint_loop == m.joint_loop
    worst = max(worst, assert_close(result.fit.percent, m.fit_percent, tol, "fit.percent"))
    assert result.estimate.parameter_names == m.parameter_names
    worst = max(worst, assert_close(result.estimate.parameters, m.parameters, tol, "parameters"))
    worst = max(worst, assert_close(result.estimate.standard_deviations,
                                    m.standard_deviations, tol, "standard_deviations"))
    if m.kind == "polynomial":
        for key in POLY_KEYS:
            worst = max(worst, assert_close(getattr(result.polynomial, key), getattr(m, key),
                                            tol, key))
        worst = max(worst, assert_close(result.estimate.noise_variance, m.noise_variance, tol,
                                        "noise_variance"))
    else:
        for key in ("A", "B", "C", "D"):
            worst = max(worst, assert_close(getattr(result.state_space, key), getattr(m, key),
                                            tol, key))
    assert set(result.details) == set(m.details)
    for key, value in m.details.items():
        if isinstance(value, str):
            assert result.details[key] == value, key
        else:
            worst = max(worst, assert_close(result.details[key], value, tol, key))
    print(f"{path.name}: worst relative difference to the CLI {worst:.3g}")
    return worst


def test_identify_arx_matches_the_cli(tmp_path):
    out = tmp_path / "arx.yaml"
    run_cli("identify", "arx", PRBS, "--orders", "4,4,1", "--estimate", "0:4", "--validate",
            "4:5.1", "--out", out)
    r = flexid.identify_arx(PRBS, orders=(4, 4, 1), estimate=(0, 4), validate="4:5.1")
    compare_fit_with_file(r, out)
    assert r.converged and r.termination == "direct" and r.iterations == 0
    assert r.cost == pytest.approx(r.report.final_cost)
    assert r.fit.data == "validation"
    assert r.details["iterations"] == r.iterations


def test_identify_rls_matches_the_cli(tmp_path):
    out = tmp_path / "rls.yaml"
    run_cli("identify", "rls", PRBS, "--orders", "2,2,1", "--forgetting", "0.999", "--out", out)
    r = flexid.identify_rls(PRBS, orders=(2, 2, 1), forgetting=0.999)
    compare_fit_with_file(r, out)


def test_identify_armax_matches_the_cli_on_the_joint_loop_log(tmp_path):
    out = tmp_path / "armax.yaml"
    run_cli("identify", "armax", JOINT, "--input", "joint_ref_rad", "--output", "tip_m",
            "--estimate", "0:3.5", "--validate", "3.5:5.1", "--max-iterations", "1000", "--out",
            out)
    r = flexid.identify_armax(JOINT, input="joint_ref_rad", output="tip_m", estimate=(0, 3.5),
                              validate=(3.5, 5.1), max_iterations=1000)
    compare_fit_with_file(r, out)
    assert r.structure == "ARMAX(6,6,4,1)"
    assert r.joint_loop["kp"] == 45 and r.joint_loop["kv"] == 1
    assert r.iterations > 0 and r.cost < r.initial_cost


def test_identify_oe_matches_the_cli(tmp_path):
    out = tmp_path / "oe.yaml"
    run_cli("identify", "oe", PRBS, "--out", out)
    r = flexid.identify_oe(PRBS)
    compare_fit_with_file(r, out)
    assert r.structure == "OE(6,6,1)"


def test_greybox_matches_the_cli(tmp_path):
    out = tmp_path / "greybox.yaml"
    run_cli("greybox", STEP, "--out", out)
    r = flexid.greybox(STEP)
    compare_fit_with_file(r, out)
    assert r.kind == "state_space" and r.outputs[:2] == ["tip_m", "joint_angle_rad"]


def test_greybox_zoh_matches_the_cli(tmp_path):
    out = tmp_path / "greybox-zoh.yaml"
    run_cli("greybox", STEP, "--method", "zoh", "--out", out)
    compare_fit_with_file(flexid.greybox(STEP, method="zoh"), out)


def test_validate_prints_what_the_cli_prints_and_reproduces_the_identify_fit(tmp_path):
    out = tmp_path / "armax.yaml"
    run_cli("identify", "armax", JOINT, "--input", "joint_ref_rad", "--output", "tip_m",
            "--estimate", "0:3.5", "--validate", "3.5:5.1", "--out", out)
    text = run_cli("validate", out, JOINT, "--range", "3.5:5.1")
    v = flexid.validate(out, JOINT, range=(3.5, 5.1))
    assert text.endswith(v.report())
    # The validation fit the identification stored is the one validate computes on that range.
    m = flexid.load_model(out)
    assert_close(v.simulation.percent, m.fit_percent, 1e-9, "validation fit")
    assert_close(v.prediction.percent, m.details["validation_prediction_fit_percent"], 1e-9,
                 "prediction fit")
    assert v.simulated.shape == v.predicted.shape
    assert v.residuals.autocorrelation[0] == pytest.approx(1.0)
    # Horizon and initial condition as in the CLI.
    text5 = run_cli("validate", out, JOINT, "--horizon", "5", "--initial-condition", "zero")
    v5 = flexid.validate(out, JOINT, horizon=5, initial_condition="zero")
    assert text5.endswith(v5.report())
    assert v5.prediction.horizon == 5 and v5.initial_condition == "zero"


def test_validate_on_arrays_is_validate_on_the_log(tmp_path):
    out = tmp_path / "oe.yaml"
    run_cli("identify", "oe", PRBS, "--orders", "2,2,1", "--out", out)
    log = flexid.read_log(PRBS)
    ts = flexid.read_log_info(PRBS).sample_period_s
    a = flexid.validate(out, PRBS)
    b = flexid.validate(out, (log["torque_Nm"], log["tip_m"]), ts=ts)
    assert b.report() == a.report()
    assert_close(b.simulated, a.simulated, 0.0, "simulated")
    with pytest.raises(ValueError, match="ts"):
        flexid.validate(out, (log["torque_Nm"], log["tip_m"]))


def test_validate_takes_a_greybox_state_space_model(tmp_path):
    out = tmp_path / "greybox.yaml"
    run_cli("greybox", STEP, "--method", "sg", "--out", out)
    val = DATA / "ist-step-validation.csv"
    text = run_cli("validate", out, val)
    v = flexid.validate(flexid.load_model(out), val)
    assert text.endswith(v.report())
    assert np.isfinite(v.simulation.percent)


def test_arrays_and_log_give_the_same_fit():
    log = flexid.read_log(PRBS)
    ts = flexid.read_log_info(PRBS).sample_period_s
    a = flexid.identify_arx(PRBS, orders=(3, 3, 1))
    b = flexid.identify_arx((log["torque_Nm"], log["tip_m"]), ts=ts, orders=(3, 3, 1))
    assert_close(b.polynomial.a, a.polynomial.a, 0.0, "a")
    assert_close(b.polynomial.b, a.polynomial.b, 0.0, "b")


def simulate_arx(a, b, nk, u, e):
    """y(t) = -sum a_i y(t-i) + sum b_j u(t-nk-j+1) + e(t), zero initial conditions."""
    y = np.zeros_like(u)
    for t in range(len(u)):
        acc = e[t]
        for i in range(1, len(a)):
            if t - i >= 0:
                acc -= a[i] * y[t - i]
        for j, bj in enumerate(b):
            if t - nk - j >= 0:
                acc += bj * u[t - nk - j]
        y[t] = acc
    return y


def test_identify_arx_recovers_an_arx_system_simulated_in_numpy():
    rng = np.random.default_rng(21)
    a = np.array([1.0, -1.5, 0.7])  # poles 0.75 +- 0.37j
    b = np.array([1.0, 0.5])
    u = rng.standard_normal(4000)
    # Noise-free: exact up to rounding.
    y = simulate_arx(a, b, 1, u, np.zeros_like(u))
    r = flexid.identify_arx((u, y), ts=0.01, orders=(2, 2, 1))
    assert_close(r.polynomial.a, a, 1e-9, "a")
    assert_close(r.polynomial.b, np.r_[0.0, b], 1e-9, "b")
    # Equation noise: the estimate is within 4 standard deviations of the truth, and the
    # standard deviations are of the size sigma / sqrt(N) says.
    sigma = 0.1
    y = simulate_arx(a, b, 1, u, sigma * rng.standard_normal(len(u)))
    r = flexid.identify_arx((u, y), ts=0.01, orders=(2, 2, 1))
    truth = np.r_[a[1:], b]
    sd = r.estimate.standard_deviations
    assert np.all(np.abs(r.estimate.parameters - truth) < 4 * sd), (r.estimate.parameters, sd)
    assert np.all(sd < 0.02)
    assert r.estimate.noise_variance == pytest.approx(sigma**2, rel=0.1)
    assert r.estimate.parameter_names == ["a1", "a2", "b1", "b2"]


def test_bad_input_raises_value_error_with_the_library_message():
    with pytest.raises(ValueError, match="no column 'nope'"):
        flexid.identify_arx(PRBS, input="nope")
    with pytest.raises(ValueError, match="na,nb,nc,nk"):
        flexid.identify_armax(PRBS, orders=(2, 2, 1))
    with pytest.raises(ValueError, match="ts"):
        flexid.identify_arx((np.ones(100), np.ones(100)))
    with pytest.raises(ValueError, match="T0:T1"):
        flexid.identify_arx(PRBS, estimate="0-4")
    with pytest.raises(ValueError, match="initial_condition"):
        flexid.validate(flexid.make_polynomial_model([1.0], [0.0, 1.0], [1.0], [1.0], 1, 1e-3),
                        PRBS, initial_condition="guess")
    with pytest.raises(ValueError, match="method"):
        flexid.greybox(STEP, method="magic")


def test_fits_in_threads_give_the_serial_numbers():
    # The fits release the GIL; two at once must not disturb each other.
    from concurrent.futures import ThreadPoolExecutor
    serial = flexid.identify_oe(PRBS, orders=(2, 2, 1)).estimate.parameters
    with ThreadPoolExecutor(max_workers=2) as pool:
        runs = list(pool.map(lambda _: flexid.identify_oe(PRBS, orders=(2, 2, 1)), range(2)))
    for r in runs:
        assert_close(r.estimate.parameters, serial, 0.0, "parameters")
