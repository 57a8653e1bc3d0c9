"""Logs from other tools through flexid.Log: the commands' --map, --columns, --skip-lines and
--ts, with the same numbers as the flexid log they were written from and as the CLI reading the
same file with the same options."""

import numpy as np
import pytest

import flexid
from conftest import DATA, assert_close, run_cli

PRBS = DATA / "ist-prbs.csv"


def write_foreign(path, header=True, preamble=("# exported by another tool", "# units: SI")):
    """ist-prbs.csv as another tool writes it: a preamble, its own column names, no time."""
    log = flexid.read_log(PRBS)
    cols = ["torque_Nm", "joint_angle_rad", "tip_m"]
    with open(path, "w") as f:
        for line in preamble:
            f.write(line + "\n")
        if header:
            f.write("u,theta,y\n")
        for row in zip(*(log[c] for c in cols)):
            f.write(",".join(repr(float(v)) for v in row) + "\n")
    return log


def test_a_mapped_file_with_a_preamble_reads_as_the_flexid_log(tmp_path):
    path = tmp_path / "other.csv"
    original = write_foreign(path)
    log = flexid.read_log(flexid.Log(path, map={"u": "torque_Nm", "theta": "joint_angle_rad",
                                                "y": "tip_m"}, ts=1e-3, skip_lines=2))
    for name in ["torque_Nm", "joint_angle_rad", "tip_m"]:
        assert_close(log[name], original[name], 0.0, name)
    assert_close(log["time_s"], np.arange(len(original["tip_m"])) * 1e-3, 1e-12, "time_s")
    # The same as keyword arguments, and the sample period reported.
    info = flexid.read_log_info(path, map={"u": "torque_Nm"}, ts=1e-3, skip_lines=2)
    assert info.sample_period_s == pytest.approx(1e-3, rel=1e-12)
    assert "torque_Nm" in info.columns and "theta" in info.columns


def test_a_headerless_file_takes_its_column_names_in_file_order(tmp_path):
    path = tmp_path / "plain.csv"
    original = write_foreign(path, header=False, preamble=())
    log = flexid.read_log(flexid.Log(path, columns=["torque_Nm", "skip", "tip_m"], ts=1e-3))
    assert "joint_angle_rad" not in log
    assert_close(log["tip_m"], original["tip_m"], 0.0, "tip_m")


def test_identify_on_a_foreign_file_matches_the_flexid_log_and_the_cli(tmp_path):
    path = tmp_path / "other.csv"
    write_foreign(path)
    fmt = dict(map={"u": "torque_Nm", "y": "tip_m"}, ts=1e-3, skip_lines=2)
    foreign = flexid.identify_arx(flexid.Log(path, **fmt), orders=[4, 4, 1], estimate=(0, 4),
                                  validate=(4, 5))
    shipped = flexid.identify_arx(PRBS, orders=[4, 4, 1], estimate=(0, 4), validate=(4, 5))
    assert_close(foreign.model.polynomial.a, shipped.model.polynomial.a, 1e-12, "a")
    assert_close(foreign.model.polynomial.b, shipped.model.polynomial.b, 1e-12, "b")
    out = tmp_path / "cli.yaml"
    run_cli("identify", "arx", path, "--map", "u=torque_Nm", "--map", "y=tip_m", "--ts", "0.001",
            "--skip-lines", "2", "--orders", "4,4,1", "--estimate", "0:4", "--validate", "4:5",
            "--out", out)
    cli = flexid.load_model(out)
    assert_close(foreign.model.polynomial.a, cli.polynomial.a, 1e-12, "a vs CLI")
    # validate and n4sid take the Log too.
    v = flexid.validate(foreign.model, flexid.Log(path, **fmt), range=(4, 5))
    w = flexid.validate(foreign.model, PRBS, range=(4, 5))
    assert v.prediction_fit_percent == pytest.approx(w.prediction_fit_percent, rel=1e-12)
    assert v.simulation_fit_percent == pytest.approx(w.simulation_fit_percent, rel=1e-9)
    n4 = flexid.identify_n4sid(flexid.Log(path, **fmt), outputs=["tip_m"], order=4)
    assert n4.order == 4


def test_bad_reading_options_name_what_was_expected(tmp_path):
    path = tmp_path / "other.csv"
    write_foreign(path)
    with pytest.raises(ValueError, match="no_such_role"):
        flexid.read_log(flexid.Log(path, map={"u": "no_such_role"}, ts=1e-3, skip_lines=2))
    with pytest.raises(ValueError, match="ts"):
        flexid.read_log(flexid.Log(path, ts=-1.0, skip_lines=2))
    with pytest.raises(ValueError, match="not both"):
        flexid.read_log(flexid.Log(path, ts=1e-3), skip_lines=2)
    with pytest.raises(ValueError, match="nosuch"):  # a name the file does not have
        flexid.read_log(flexid.Log(path, map={"nosuch": "tip_m"}, ts=1e-3, skip_lines=2))
