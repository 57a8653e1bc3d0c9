"""flexid.identify_n4sid: against the CLI's model file on the shipped log (to 1e-9), and on
numpy arrays of a known two-mode, two-output system (poles, order, fits)."""

import numpy as np
import pytest

import flexid
from conftest import DATA, run_cli
from test_ident import compare_fit_with_file

JOINT = DATA / "ist-joint-prbs-kp45.csv"


def test_identify_n4sid_matches_the_cli_on_the_joint_loop_log(tmp_path):
    out = tmp_path / "n4sid.yaml"
    run_cli("identify", "n4sid", JOINT, "--input", "joint_ref_rad", "--outputs",
            "tip_m,joint_angle_rad", "--estimate", "0:3.5", "--validate", "3.5:5.1", "--out", out)
    r = flexid.identify_n4sid(JOINT, input="joint_ref_rad", outputs=["tip_m", "joint_angle_rad"],
                              estimate=(0, 3.5), validate="3.5:5.1")
    compare_fit_with_file(r, out)
    assert isinstance(r, flexid.N4sidResult)
    assert r.kind == "state_space" and r.method.startswith("n4sid")
    assert r.outputs == ["tip_m", "joint_angle_rad"] and r.inputs == ["joint_ref_rad"]
    assert r.order == r.A.shape[0] == int(r.details["order"])
    assert len(r.singular_values) == 2 * r.horizon
    assert np.all(np.diff(r.singular_values) <= 0)
    assert set(r.fit_percent_per_output) == {"tip_m", "joint_angle_rad"}
    assert r.fit.percent == pytest.approx(r.validation_fit_percent_per_output["tip_m"])
    assert r.joint_loop is not None
    m = flexid.load_model(out)
    assert r.state_space.A.shape == m.A.shape
    r.save(tmp_path / "again.yaml")
    with pytest.raises(RuntimeError, match="overwrite=True"):
        r.save(tmp_path / "again.yaml")


def two_mode_system():
    def block(r, w):
        return r * np.array([[np.cos(w), -np.sin(w)], [np.sin(w), np.cos(w)]])

    a = np.zeros((4, 4))
    a[:2, :2] = block(0.985, 0.25)
    a[2:, 2:] = block(0.993, 0.9)
    b = np.array([[1.0], [0.0], [0.6], [0.3]])
    c = np.array([[1.0, 0.5, 0.8, -0.4], [-0.3, 1.0, 0.2, 0.9]])
    return a, b, c


def simulate(a, b, c, u):
    x = np.zeros(a.shape[0])
    y = np.empty((len(u), c.shape[0]))
    for t, ut in enumerate(u):
        y[t] = c @ x
        x = a @ x + b[:, 0] * ut
    return y


def test_identify_n4sid_on_arrays_recovers_a_two_mode_two_output_system():
    a, b, c = two_mode_system()
    rng = np.random.default_rng(4)
    u = np.repeat(rng.choice([-1.0, 1.0], size=1000), 3)
    y = simulate(a, b, c, u)
    r = flexid.identify_n4sid((u, y), ts=1e-3, outputs=["tip_m", "joint_angle_rad"])
    assert r.order == 4 and r.stable
    truth = np.sort_complex(np.linalg.eigvals(a))
    assert np.max(np.abs(np.sort_complex(r.poles) - truth)) < 1e-8
    assert min(r.fit_percent_per_output.values()) > 99.9
    assert r.sample_period_s == 1e-3 and r.inputs == ["torque_Nm"]
    # Held-out arrays, and the order given instead of chosen.
    u2 = np.repeat(rng.choice([-1.0, 1.0], size=600), 3)
    r2 = flexid.identify_n4sid((u, y), ts=1e-3, order=4, validate=(u2, simulate(a, b, c, u2)))
    assert r2.fit.data == "validation"
    assert min(r2.validation_fit_percent_per_output.values()) > 99.9
    assert list(r2.validation_fit_percent_per_output) == ["y1", "y2"]


def test_identify_n4sid_bad_input_is_a_value_error_naming_the_parameter():
    u = np.ones(100)
    with pytest.raises(ValueError, match="u and Y"):
        flexid.identify_n4sid((u, np.ones((90, 2))), ts=1e-3)
    with pytest.raises(ValueError, match="ts"):
        flexid.identify_n4sid((u, np.arange(100.0)), ts=None)
    with pytest.raises(ValueError, match="no column 'nope'"):
        flexid.identify_n4sid(JOINT, input="joint_ref_rad", outputs=["nope"])
