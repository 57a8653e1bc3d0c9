"""Model files and logs: flexid.load_model / save_model / read_log against the files the CLI
writes and reads."""

import numpy as np
import pytest

import flexid
from conftest import DATA, assert_close, run_cli


def test_load_model_reads_the_physical_model_flexid_model_writes(tmp_path):
    path = tmp_path / "nominal.yaml"
    run_cli("model", "--preset", "ist-rig", "--format", "yaml", "--out", path)
    m = flexid.load_model(path)
    assert m.kind == "physical"
    assert m.preset == "ist-rig"
    assert m.inputs == ["torque_Nm"]
    d = m.to_dict()
    assert d["kind"] == "physical" and d["physical"]["elements"] == m.elements


def test_save_model_round_trips_an_identified_model_and_the_cli_reads_it(tmp_path):
    cli_file = tmp_path / "arx.yaml"
    run_cli("identify", "arx", DATA / "ist-prbs.csv", "--orders", "4,4,1", "--out", cli_file)
    m = flexid.load_model(cli_file)
    assert m.kind == "polynomial" and (m.na, m.nb, m.nk) == (4, 4, 1)
    assert m.polynomial.a[0] == 1.0 and m.polynomial.b.shape == (5,)
    again = tmp_path / "again.yaml"
    flexid.save_model(m, again)
    m2 = flexid.load_model(again)
    for key in ("a", "b", "c", "f"):
        assert_close(getattr(m2, key), getattr(m, key), 0.0, key)
    assert_close(m2.parameters, m.parameters, 0.0, "parameters")
    assert m2.details["loss"] == m.details["loss"]
    # The file Python wrote is one the commands take: validate prints the same fit for both.
    a = run_cli("validate", cli_file, DATA / "ist-prbs.csv")
    b = run_cli("validate", again, DATA / "ist-prbs.csv")
    assert a.splitlines()[1:] == b.splitlines()[1:]
    with pytest.raises(RuntimeError, match=r"refusing to overwrite.*overwrite=True"):
        flexid.save_model(m, again)


def test_a_model_made_in_python_is_validated_by_the_cli_as_by_python(tmp_path):
    m = flexid.make_polynomial_model(a=[1.0, -0.9], b=[0.0, 0.5], c=[1.0], f=[1.0], nk=1,
                                     sample_period_s=1e-3)
    path = tmp_path / "made.yaml"
    flexid.save_model(m, path)
    text = run_cli("validate", path, DATA / "ist-prbs.csv")
    v = flexid.validate(m, DATA / "ist-prbs.csv")
    assert text.endswith(v.report())


def test_state_space_model_fields_are_numpy_arrays(tmp_path):
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    m = flexid.make_state_space_model(A, [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    path = tmp_path / "ss.yaml"
    flexid.save_model(m, path)
    back = flexid.load_model(path)
    assert back.kind == "state_space" and back.is_continuous()
    assert_close(back.A, A, 0.0, "A")
    assert back.state_space.B.shape == (2, 1)


def test_read_log_returns_the_csv_columns_exactly():
    path = DATA / "ist-step-identification.csv"
    log = flexid.read_log(path)
    with open(path) as f:
        header = f.readline().strip().split(",")
    raw = np.loadtxt(path, delimiter=",", skiprows=1)
    assert list(log) == header
    for i, name in enumerate(header):
        assert_close(log[name], raw[:, i], 0.0, name)
    info = flexid.read_log_info(path)
    assert info.sample_period_s == pytest.approx(5e-4, rel=1e-12)
    assert info.metadata["preset"] == "ist-rig"


def test_read_log_frame_is_a_dataframe_or_says_pandas_is_missing():
    try:
        import pandas  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="needs pandas"):
            flexid.read_log_frame(DATA / "ist-prbs.csv")
        return
    frame = flexid.read_log_frame(DATA / "ist-prbs.csv")
    log = flexid.read_log(DATA / "ist-prbs.csv")
    assert list(frame.columns) == list(log)
    for name in log:
        assert_close(frame[name].to_numpy(), log[name], 0.0, name)
    assert frame.attrs["sample_period_s"] == pytest.approx(flexid.read_log_info(
        DATA / "ist-prbs.csv").sample_period_s, rel=0)
    # The frame is pandas' own: its arithmetic agrees with numpy's on the same columns.
    assert frame["torque_Nm"].abs().max() == np.abs(log["torque_Nm"]).max()


def test_bad_files_raise_value_error_naming_file_and_key(tmp_path):
    bad = tmp_path / "bad-model.yaml"
    bad.write_text("format: flexid-model\nformat_version: 1\nkind: polynomial\n"
                   "sample_period_s: 0.001\ninputs: [torque_Nm]\noutputs: [tip_m]\n"
                   "polynomial:\n  a: [2, 0.5]\n  b: [0, 1]\n  nk: 1\n")
    with pytest.raises(ValueError, match="bad-model.yaml"):
        flexid.load_model(bad)
    log = tmp_path / "bad.csv"
    log.write_text("time_s,torque_Nm\n0,0\n0.001,zero\n")
    with pytest.raises(ValueError, match=r"bad.csv:3"):
        flexid.read_log(log)
    with pytest.raises(ValueError):
        flexid.make_polynomial_model(a=[2.0], b=[0.0, 1.0], c=[1.0], f=[1.0], nk=1,
                                     sample_period_s=1e-3)
