"""flexid.frf, modes, identify_tfest, response_band, pole_zero_confidence and
design_uncertainty: against the CLI's files on the shipped log (to 1e-9), and against numpy
derivations on known systems (the exact frequency response, sampled covariances)."""

import csv

import numpy as np
import pytest

import flexid
from conftest import DATA, run_cli

JOINT = DATA / "ist-joint-prbs-kp45.csv"


def second_order(n=8000, seed=3):
    """y = b1 q^-1 / (1 + a1 q^-1 + a2 q^-2) u + 1e-4 e at 1 ms: poles 0.998 e^{+-j0.05} (8 Hz,
    damping 0.04)."""
    r, th = 0.998, 0.05
    a = np.array([1.0, -2 * r * np.cos(th), r * r])
    b1 = 0.01
    rng = np.random.default_rng(seed)
    u = rng.choice([-1.0, 1.0], size=n)
    y = np.zeros(n)
    for t in range(n):
        y[t] = (b1 * u[t - 1] if t >= 1 else 0.0) - a[1] * (y[t - 1] if t >= 1 else 0.0) \
            - a[2] * (y[t - 2] if t >= 2 else 0.0)
    return u, y + 1e-4 * rng.standard_normal(n), a, b1


def test_frf_of_arrays_matches_the_exact_response_where_coherent():
    u, y, a, b1 = second_order()
    e = flexid.frf((u, y), ts=1e-3, method="lrm")
    z = np.exp(1j * 2 * np.pi * e.frequency_hz * 1e-3)
    g = b1 / z / (1 + a[1] / z + a[2] / z ** 2)
    good = e.coherence[:, 0] > 0.9
    assert good.sum() > 100
    err_db = 20 * np.log10(np.abs(e.response[good, 0]) / np.abs(g[good]))
    assert np.max(np.abs(err_db)) < 1.0
    assert e.reference == "none" and e.outputs == ["y1"]


def test_frf_of_the_shipped_log_matches_the_cli(tmp_path):
    out = tmp_path / "frf.csv"
    run_cli("frf", JOINT, "--output", "tip_m", "--method", "lrm", "--out", out)
    e = flexid.frf(JOINT, outputs=["tip_m"], method="lrm")
    assert e.reference == "joint_ref_rad"  # recorded under the PD loop: reference as instrument
    with open(out) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(e.frequency_hz)
    f_cli = np.array([float(r["frequency_hz"]) for r in rows])
    g_cli = np.array([float(r["tip_m_re"]) + 1j * float(r["tip_m_im"]) for r in rows])
    np.testing.assert_allclose(e.frequency_hz, f_cli, rtol=1e-9)
    np.testing.assert_allclose(e.response[:, 0], g_cli, rtol=1e-8, atol=1e-12)


def test_modes_and_tfest_find_the_resonance_of_a_known_system():
    u, y, a, b1 = second_order()
    # The continuous pole of z = 0.998 e^{j0.05}: s = ln z / T.
    s = np.log(0.998 * np.exp(0.05j)) / 1e-3
    f_true, zeta_true = abs(s) / (2 * np.pi), -s.real / abs(s)
    m = flexid.modes((u, y), ts=1e-3, count=1, band=(1.0, 40.0))
    assert len(m) == 1
    assert m[0].frequency_hz == pytest.approx(f_true, rel=5e-3)
    assert m[0].damping_ratio == pytest.approx(zeta_true, rel=0.1)
    e = flexid.frf((u, y), ts=1e-3, method="lrm")
    t = flexid.identify_tfest(e, poles=2, zeros=0, band=(1.0, 40.0))
    assert t.frequency_hz[0] == pytest.approx(f_true, rel=5e-3)
    assert t.damping_ratio[0] == pytest.approx(zeta_true, rel=0.1)
    assert t.model.sample_period_s == 0.0  # continuous, a model like any other
    assert t.fit_percent > 90


def armax_model(tmp_path):
    out = tmp_path / "armax.yaml"
    run_cli("identify", "armax", JOINT, "--input", "joint_ref_rad", "--output", "tip_m",
            "--estimate", "0:3.5", "--validate", "3.5:5.1", "--out", out)
    return out


def test_response_band_matches_numpy_sampling_of_the_files_covariance(tmp_path):
    path = armax_model(tmp_path)
    m = flexid.load_model(path)
    d = flexid.model_to_dict(m)
    theta = np.array(d["estimate"]["parameters"])
    sd = np.array(d["estimate"]["standard_deviations"])
    corr = np.array(d["estimate"]["correlations"])
    cov = np.outer(sd, sd) * corr
    poly = d["polynomial"]
    na, nb, nk = poly["na"], poly["nb"], poly["nk"]
    f = np.array([0.5, 2.0, 5.0])
    b = flexid.response_band(path, f)
    rng = np.random.default_rng(5)
    draws = rng.multivariate_normal(theta, cov, size=20000, method="eigh")
    zinv = np.exp(-1j * 2 * np.pi * f * m.sample_period_s)

    def mag_db(p):
        a = np.concatenate([[1.0], p[:na]])
        bb = np.concatenate([np.zeros(nk), p[na:na + nb]])
        av = sum(c * zinv ** k for k, c in enumerate(a))
        bv = sum(c * zinv ** k for k, c in enumerate(bb))
        return 20 * np.log10(np.abs(bv / av))

    np.testing.assert_allclose(b.magnitude_db, mag_db(theta), atol=1e-7)  # dB
    spread = np.std([mag_db(p) for p in draws], axis=0)
    np.testing.assert_allclose(spread / b.magnitude_db_std, 1.0, atol=0.1)


def test_pole_zero_confidence_in_the_s_plane_is_the_tustin_image(tmp_path):
    path = armax_model(tmp_path)
    d = flexid.model_to_dict(flexid.load_model(path))
    ts = d["sample_period_s"]
    poly = d["polynomial"]
    zeros_z = np.roots(np.array(poly["b"])[poly["nk"]:])
    poles, zeros = flexid.pole_zero_confidence(path, plane="s")
    got = np.sort_complex(np.array([r.value for r in zeros]))
    want = np.sort_complex(2 / ts * (zeros_z - 1) / (zeros_z + 1))
    np.testing.assert_allclose(got, want, rtol=1e-7)
    assert all(np.all(np.isfinite(r.covariance)) for r in poles)


def test_design_uncertainty_matches_the_cli_envelope(tmp_path):
    path = armax_model(tmp_path)
    env = tmp_path / "env.csv"
    run_cli("design", "inversion", "--joint-input", "--model", path, "--yf", "-0.35", "--tf",
            "2.7", "--uncertainty", "30", "--uncertainty-seed", "4", "--uncertainty-out", env)
    u = flexid.design_uncertainty(path, samples=30, seed=4, kind="inversion-joint", yf=-0.35,
                                  tf=2.7)
    data = np.loadtxt(env, delimiter=",", skiprows=1)
    assert u.signal == "joint_ref_rad" and u.designed == 30
    np.testing.assert_allclose(u.time_s, data[:, 0], rtol=1e-9, atol=1e-12)
    for k, col in enumerate([u.nominal, u.mean, u.std, u.p2_5, u.p97_5, u.min, u.max], start=1):
        np.testing.assert_allclose(col, data[:, k], rtol=1e-8, atol=1e-12)
    assert len(u.unstable_zeros) == 2
    physical = tmp_path / "ist.yaml"
    physical.write_text(run_cli("model", "--preset", "ist", "--format", "yaml"))
    with pytest.raises(ValueError, match="polynomial model"):
        flexid.design_uncertainty(physical, samples=2, yf=0.1, tf=1.0)
