"""flexid from Python: model files, logs, identification, validation, controller design and
simulation of single-link flexible manipulators (docs/python.md).

Every function calls the C++ libraries the ``flexid`` command calls (the extension ``_flexid``),
with the options of the command of the same name, in the same units and with the same defaults.
Results are dataclasses whose fields are the keys of the file the command writes for the same
thing (docs/model-format.md): ``result.fit.percent``, ``result.estimate.parameters``,
``result.details["loss"]``, ``result.polynomial.a``. Bad input raises ValueError with the
library's message, which names the file, the key or the option.

Subspace identification (``identify_n4sid``, PO-MOESP) gives a multi-output discrete
state-space model (``N4sidResult``: the model file's keys plus the singular values, order,
per-output fits, poles and A, B, C, D, x0).
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _flexid
from ._flexid import (  # noqa: F401  (re-exported)
    Controller,
    Fit,
    FitReport,
    ModelFile,
    PhysicalParams,
    ResidualTest,
    __version__,
    controller_kinds,
    make_polynomial_model,
    make_state_space_model,
    preset_names,
)

__all__ = [
    "Controller", "ModelFile", "PhysicalParams", "Fit", "FitReport", "ResidualTest",
    "FitResult", "ValidationResult", "DesignResult", "ClosedLoopResult", "SimulationResult",
    "load_model", "save_model", "model_to_dict", "make_polynomial_model",
    "make_state_space_model", "Log", "read_log", "read_log_info", "read_log_frame",
    "identify_arx", "identify_rls", "identify_armax", "identify_oe", "identify_n4sid",
    "N4sidResult", "greybox", "validate",
    "design", "design_inversion", "design_inversion_joint", "design_pf_imc", "design_pf_normal",
    "controller_kinds", "simulate", "simulate_closed_loop", "load_controller",
    "physical_params", "preset_names", "__version__",
    "Frf", "frf", "Mode", "modes", "TfestResult", "identify_tfest", "ResponseBand",
    "response_band", "RootConfidence", "pole_zero_confidence", "DesignUncertainty",
    "design_uncertainty",
]

PathLike = Union[str, "os.PathLike[str]"]


# ---------------------------------------------------------------------------------------------
# Files: paths as str or os.PathLike.


def load_model(path: PathLike) -> ModelFile:
    """Reads a model file of any kind (YAML or JSON); ValueError names the file and key."""
    return _flexid.load_model(os.fspath(path))


def _overwrite_message(e: RuntimeError) -> RuntimeError:
    """The library's refusal names the commands' flag; here the argument is overwrite."""
    text = str(e).replace("(--force replaces it)", "(overwrite=True replaces it)")
    return RuntimeError(text)


def save_model(model: ModelFile, path: PathLike, overwrite: bool = False) -> None:
    """Checks and writes a model file (.json: JSON); RuntimeError when the file exists and
    overwrite is not given."""
    try:
        _flexid.save_model(model, os.fspath(path), overwrite)
    except RuntimeError as e:
        raise _overwrite_message(e) from None


def load_controller(path: PathLike, sample_period_s: float = 1e-3) -> Controller:
    """Reads a controller file (`flexid design --out`, or the rig's open-loop / joint-pd)."""
    return _flexid.load_controller(os.fspath(path), sample_period_s)


def physical_params(preset: str = "ist-rig", params: Optional[PathLike] = None) -> PhysicalParams:
    """Rig parameters of a preset (preset_names()) or of a parameter file."""
    return _flexid.physical_params(preset, "" if params is None else os.fspath(params))


_controller_save = Controller.save


def _save_controller(self: Controller, path: PathLike, overwrite: bool = False) -> None:
    """Writes the controller file (what `flexid design --out` writes)."""
    try:
        _controller_save(self, os.fspath(path), overwrite)
    except RuntimeError as e:
        raise _overwrite_message(e) from None


Controller.save = _save_controller  # type: ignore[method-assign]


# ---------------------------------------------------------------------------------------------
# Model files: nested views with the keys of the file.


@dataclass
class FitSummary:
    """The file's ``fit``: percent, kind, data."""
    percent: float
    kind: str
    data: str


@dataclass
class Estimate:
    """The file's ``estimate``."""
    parameter_names: List[str]
    parameters: np.ndarray
    standard_deviations: np.ndarray
    correlations: np.ndarray
    noise_variance: float


@dataclass
class Polynomial:
    """The file's ``polynomial`` (idpoly convention, ascending powers of q^-1)."""
    na: int
    nb: int
    nc: int
    nf: int
    nk: int
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    f: np.ndarray
    continuous_method: str
    prewarp_rad_s: float


@dataclass
class StateSpace:
    """The file's ``state_space``."""
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    state_names: List[str]


def _fit_summary(m: ModelFile) -> FitSummary:
    return FitSummary(m.fit_percent, m.fit_kind, m.fit_data)


def _estimate(m: ModelFile) -> Estimate:
    return Estimate(list(m.parameter_names), m.parameters, m.standard_deviations,
                    m.correlations, m.noise_variance)


def _polynomial(m: ModelFile) -> Optional[Polynomial]:
    if m.kind != "polynomial":
        return None
    return Polynomial(m.na, m.nb, m.nc, m.nf, m.nk, m.a, m.b, m.c, m.f, m.continuous_method,
                      m.prewarp_rad_s)


def _state_space(m: ModelFile) -> Optional[StateSpace]:
    if m.kind != "state_space":
        return None
    return StateSpace(m.A, m.B, m.C, m.D, list(m.state_names))


def model_to_dict(m: ModelFile) -> Dict[str, Any]:
    """The model as a nested dict with the keys of its file (docs/model-format.md)."""
    d: Dict[str, Any] = {"kind": m.kind, "name": m.name, "method": m.method,
                         "structure": m.structure, "command": m.command,
                         "data": {"logs": list(m.logs),
                                  "estimation_range_s": m.estimation_range_s,
                                  "validation_range_s": m.validation_range_s,
                                  "validation_log": m.validation_log},
                         "inputs": list(m.inputs), "outputs": list(m.outputs),
                         "sample_period_s": m.sample_period_s, "joint_loop": m.joint_loop,
                         "fit": _fit_summary(m).__dict__, "warnings": list(m.warnings),
                         "estimate": _estimate(m).__dict__, "details": m.details}
    if m.kind == "polynomial":
        d["polynomial"] = _polynomial(m).__dict__
    elif m.kind == "state_space":
        d["state_space"] = _state_space(m).__dict__
    else:
        d["physical"] = {"preset": m.preset, "elements": m.elements}
    return d


ModelFile.to_dict = model_to_dict  # type: ignore[attr-defined]
ModelFile.fit = property(_fit_summary)  # type: ignore[attr-defined]
ModelFile.estimate = property(_estimate)  # type: ignore[attr-defined]
ModelFile.polynomial = property(_polynomial)  # type: ignore[attr-defined]
ModelFile.state_space = property(_state_space)  # type: ignore[attr-defined]


def _as_model(model: Union[ModelFile, PathLike]) -> Tuple[ModelFile, str]:
    if isinstance(model, ModelFile):
        return model, "model"
    path = os.fspath(model)
    return load_model(path), path


# ---------------------------------------------------------------------------------------------
# Logs.


@dataclass(frozen=True)
class Log:
    """A log file with how to read it when another tool wrote it: the commands' ``--map``,
    ``--columns``, ``--skip-lines`` and ``--ts`` (docs/log-format.md, "Logs from other tools").
    Every function that takes a log path takes a Log too::

        flexid.identify_arx(flexid.Log("run.csv", map={"u": "torque_Nm", "y": "tip_m"},
                                       ts=1e-3, skip_lines=2))

    map: the file's column name -> flexid column (its role); columns: a headerless file's column
    names in file order ("" or "skip" to drop one); ts: the sample period [s] (needed without a
    time_s column, else checked against it); skip_lines: lines before the header or the data."""
    path: PathLike
    map: Optional[Dict[str, str]] = None
    columns: Optional[Sequence[str]] = None
    ts: Optional[float] = None
    skip_lines: int = 0

    def _format(self):
        f = _flexid._LogFormat()
        if self.map:
            f.column_map = {str(k): str(v) for k, v in self.map.items()}
        if self.columns:
            f.plain_columns = [str(c) for c in self.columns]
        if self.ts is not None:
            if not float(self.ts) > 0:
                raise ValueError(f"ts: the sample period must be > 0 s, got {self.ts}")
            f.sample_period_s = float(self.ts)
        if int(self.skip_lines) < 0:
            raise ValueError(f"skip_lines: expected >= 0, got {self.skip_lines}")
        f.skip_lines = int(self.skip_lines)
        return f


def _is_log(data) -> bool:
    return isinstance(data, (str, os.PathLike, Log))


def _log_source(data):
    """(path, format) of a log path or a Log."""
    if isinstance(data, Log):
        return os.fspath(data.path), data._format()
    return os.fspath(data), _flexid._LogFormat()


def _read(path, map, columns, ts, skip_lines):
    log = path if isinstance(path, Log) else Log(path, map, columns, ts, skip_lines)
    if isinstance(path, Log) and (map or columns or ts is not None or skip_lines):
        raise ValueError("give the reading options in the Log or as arguments, not both")
    return _flexid._read_log(*_log_source(log))


def read_log(path: Union[PathLike, Log], *, map: Optional[Dict[str, str]] = None,
             columns: Optional[Sequence[str]] = None, ts: Optional[float] = None,
             skip_lines: int = 0) -> Dict[str, np.ndarray]:
    """Column name -> numpy array of a flexid log (CSV + sidecar) or another tool's file, read
    as the commands read it (every sample checked; ValueError names file, line and column).
    map, columns, ts, skip_lines: as Log (another tool's file)."""
    names, data, _, _, _ = _read(path, map, columns, ts, skip_lines)
    return {n: np.array(data[:, i]) for i, n in enumerate(names)}


@dataclass
class LogInfo:
    """A log's sample period, flattened sidecar metadata and reader warnings."""
    sample_period_s: float
    columns: List[str]
    metadata: Dict[str, str]
    warnings: List[str]


def read_log_info(path: Union[PathLike, Log], *, map: Optional[Dict[str, str]] = None,
                  columns: Optional[Sequence[str]] = None, ts: Optional[float] = None,
                  skip_lines: int = 0) -> LogInfo:
    names, _, period, metadata, warnings = _read(path, map, columns, ts, skip_lines)
    return LogInfo(period, list(names), dict(metadata), list(warnings))


def read_log_frame(path: Union[PathLike, Log], *, map: Optional[Dict[str, str]] = None,
                   columns: Optional[Sequence[str]] = None, ts: Optional[float] = None,
                   skip_lines: int = 0):
    """The log as a pandas DataFrame (columns as in the CSV; ``attrs`` hold the sample period
    and the sidecar's metadata). Needs pandas. map, columns, ts, skip_lines: as Log."""
    try:
        import pandas as pd
    except ImportError as e:  # pragma: no cover - depends on the machine
        raise ImportError("flexid.read_log_frame needs pandas (Debian: python3-pandas; "
                          "pip: pandas); flexid.read_log returns the same columns as a dict of "
                          "numpy arrays without it") from e
    names, data, period, metadata, _ = _read(path, map, columns, ts, skip_lines)
    frame = pd.DataFrame(np.array(data), columns=list(names))
    frame.attrs["sample_period_s"] = period
    frame.attrs["metadata"] = dict(metadata)
    return frame


# ---------------------------------------------------------------------------------------------
# Identification.


@dataclass
class FitResult:
    """A fitted model with the keys of the model file ``flexid identify/greybox --out`` writes
    (``fit``, ``estimate``, ``details``, ``polynomial`` or ``state_space``), the file itself
    (``model``: save_model(result.model, path) writes it) and the fit report (``report``)."""
    kind: str
    method: str
    structure: str
    inputs: List[str]
    outputs: List[str]
    sample_period_s: float
    joint_loop: Optional[Dict[str, Any]]
    fit: FitSummary
    warnings: List[str]
    estimate: Estimate
    polynomial: Optional[Polynomial]
    state_space: Optional[StateSpace]
    details: Dict[str, Any]
    model: ModelFile = field(repr=False)
    report: FitReport = field(repr=False)

    @property
    def cost(self) -> float:
        """1/2 sum e^2 over the estimation data at the estimate."""
        return self.report.final_cost

    @property
    def initial_cost(self) -> float:
        return self.report.initial_cost

    @property
    def iterations(self) -> int:
        return self.report.iterations

    @property
    def converged(self) -> bool:
        return self.report.converged

    @property
    def termination(self) -> str:
        return self.report.termination

    @property
    def fit_percent(self) -> float:
        """fit.percent: the validation simulation fit when validated, else the estimation one."""
        return self.fit.percent

    @property
    def parameters(self) -> np.ndarray:
        return self.estimate.parameters

    def save(self, path: PathLike, overwrite: bool = False) -> None:
        save_model(self.model, os.fspath(path), overwrite)


def _fit_result(r) -> FitResult:
    m = r.model
    return FitResult(kind=m.kind, method=m.method, structure=m.structure, inputs=list(m.inputs),
                     outputs=list(m.outputs), sample_period_s=m.sample_period_s,
                     joint_loop=m.joint_loop, fit=_fit_summary(m), warnings=list(m.warnings),
                     estimate=_estimate(m), polynomial=_polynomial(m),
                     state_space=_state_space(m), details=m.details, model=m, report=r.report)


def _range(value, what: str) -> Optional[Tuple[float, float]]:
    """(t0, t1), "T0:T1" or None."""
    if value is None:
        return None
    if isinstance(value, str):
        parts = value.split(":")
        if len(parts) != 2:
            raise ValueError(f"{what}: expected T0:T1 [s], got '{value}'")
        try:
            value = (float(parts[0]), float(parts[1]))
        except ValueError:
            raise ValueError(f"{what}: expected T0:T1 [s], got '{value}'") from None
    t0, t1 = (float(v) for v in value)
    if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
        raise ValueError(f"{what}: expected T0 < T1 [s], got {t0}:{t1}")
    return (t0, t1)


def _looks_like_range(value) -> bool:
    if isinstance(value, (tuple, list)):
        return True
    if isinstance(value, str):
        parts = value.split(":")
        if len(parts) == 2:
            try:
                float(parts[0]), float(parts[1])
                return True
            except ValueError:
                return False
    return False


def _log_and_validation(data, validate):
    """(path, format, validation range, validation log) of a log given to identify_*: validate
    is a range of it or another log, read with the same options."""
    v_range, v_log = None, ""
    if validate is not None:
        if _looks_like_range(validate):
            v_range = _range(validate, "validate")
        else:
            v_log = os.fspath(validate.path if isinstance(validate, Log) else validate)
    path, fmt = _log_source(data)
    return path, fmt, v_range, v_log


def _identify(method: str, data, orders, input: str, output: str, estimate, validate,
              max_iterations: int, forgetting: float, continuous: str, prewarp: float,
              initial_condition: str, ts: Optional[float]) -> FitResult:
    orders = [] if orders is None else [int(o) for o in orders]
    if _is_log(data):
        if ts is not None:
            raise ValueError("ts: the sample period of a log comes from the log (or Log(ts=))")
        path, fmt, v_range, v_log = _log_and_validation(data, validate)
        r = _flexid._identify_log(method, path, orders, input, output,
                                  _range(estimate, "estimate"), v_range, v_log, max_iterations,
                                  forgetting, continuous, prewarp, initial_condition, fmt)
    else:
        if estimate is not None:
            raise ValueError("estimate: a time range applies to a log; slice the arrays instead")
        try:
            u, y = data
        except (TypeError, ValueError):
            raise ValueError("data: a log path or a pair (u, y) of 1-D arrays") from None
        if ts is None:
            raise ValueError("ts: the sample period [s] is required with arrays")
        u_val = y_val = None
        if validate is not None:
            try:
                u_val, y_val = validate
            except (TypeError, ValueError):
                raise ValueError("validate: a pair (u, y) of 1-D arrays with array data") from None
            u_val = np.ascontiguousarray(u_val, dtype=float).ravel()
            y_val = np.ascontiguousarray(y_val, dtype=float).ravel()
        r = _flexid._identify_arrays(method, np.ascontiguousarray(u, dtype=float).ravel(),
                                     np.ascontiguousarray(y, dtype=float).ravel(), float(ts),
                                     orders, u_val, y_val, max_iterations, forgetting,
                                     continuous, prewarp, initial_condition, input, output)
    return _fit_result(r)


_DEFAULT_MAX_ITERATIONS = 1000  # ident::kDefaultMaxIterations, identify --max-iterations


def identify_arx(data, *, orders: Optional[Sequence[int]] = None, input: str = "torque_Nm",
                 output: str = "tip_m", estimate=None, validate=None, ts: Optional[float] = None,
                 continuous: str = "tustin", prewarp: float = 0.0,
                 initial_condition: str = "estimate") -> FitResult:
    """ARX by QR least squares, as ``flexid identify arx``. data: a log path, or (u, y) arrays
    with ts [s]. orders: na, nb, nk (default 6, 6, 1). estimate: (t0, t1) [s] of the log;
    validate: (t0, t1), "T0:T1", another log, or (u, y) arrays."""
    return _identify("arx", data, orders, input, output, estimate, validate,
                     _DEFAULT_MAX_ITERATIONS, 1.0, continuous, prewarp, initial_condition, ts)


def identify_rls(data, *, orders: Optional[Sequence[int]] = None, input: str = "torque_Nm",
                 output: str = "tip_m", estimate=None, validate=None, ts: Optional[float] = None,
                 forgetting: float = 1.0, continuous: str = "tustin", prewarp: float = 0.0,
                 initial_condition: str = "estimate") -> FitResult:
    """ARX by recursive least squares, as ``flexid identify rls`` (forgetting in (0, 1])."""
    return _identify("rls", data, orders, input, output, estimate, validate,
                     _DEFAULT_MAX_ITERATIONS, forgetting, continuous, prewarp, initial_condition,
                     ts)


def identify_armax(data, *, orders: Optional[Sequence[int]] = None, input: str = "torque_Nm",
                   output: str = "tip_m", estimate=None, validate=None,
                   ts: Optional[float] = None, max_iterations: int = _DEFAULT_MAX_ITERATIONS,
                   continuous: str = "tustin", prewarp: float = 0.0,
                   initial_condition: str = "estimate") -> FitResult:
    """ARMAX by the prediction-error method, as ``flexid identify armax``. orders: na, nb, nc,
    nk (default 6, 6, 4, 1: seed ch. 5)."""
    return _identify("armax", data, orders, input, output, estimate, validate, max_iterations,
                     1.0, continuous, prewarp, initial_condition, ts)


def identify_oe(data, *, orders: Optional[Sequence[int]] = None, input: str = "torque_Nm",
                output: str = "tip_m", estimate=None, validate=None, ts: Optional[float] = None,
                max_iterations: int = _DEFAULT_MAX_ITERATIONS, continuous: str = "tustin",
                prewarp: float = 0.0, initial_condition: str = "estimate") -> FitResult:
    """Output error by the prediction-error method, as ``flexid identify oe``. orders: nb, nf,
    nk (default 6, 6, 1)."""
    return _identify("oe", data, orders, input, output, estimate, validate, max_iterations, 1.0,
                     continuous, prewarp, initial_condition, ts)


@dataclass
class N4sidResult(FitResult):
    """An n4sid fit (``flexid identify n4sid``): the model file's keys as in FitResult (kind
    state_space, discrete), and the subspace fit itself: ``order``, ``horizon`` (block rows),
    ``singular_values`` (all of them, largest first: the order is their largest gap),
    ``order_gap_decades``, ``fit_percent_per_output`` and ``validation_fit_percent_per_output``
    (output name -> %, simulation from an estimated x0), ``poles`` (z), ``stable``, and the
    matrices ``A``, ``B``, ``C``, ``D``, ``x0``."""
    order: int
    horizon: int
    singular_values: np.ndarray
    order_gap_decades: float
    fit_percent_per_output: Dict[str, float]
    validation_fit_percent_per_output: Dict[str, float]
    poles: np.ndarray
    stable: bool
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    x0: np.ndarray


def _n4sid_result(r) -> N4sidResult:
    m, f = r.model, r.fit
    base = _fit_result(r)
    names = list(m.outputs)
    per = lambda v: {n: float(v[i]) for i, n in enumerate(names)} if len(v) else {}  # noqa: E731
    return N4sidResult(**{k: getattr(base, k) for k in base.__dataclass_fields__},
                       order=f.order, horizon=f.horizon, singular_values=f.singular_values,
                       order_gap_decades=f.order_gap_decades,
                       fit_percent_per_output=per(f.fit_percent),
                       validation_fit_percent_per_output=per(f.validation_fit_percent),
                       poles=f.poles, stable=f.stable, A=f.A, B=f.B, C=f.C, D=f.D, x0=f.x0)


def _as_columns(a, what: str) -> np.ndarray:
    """A 1-D array (one column) or a 2-D samples x columns array, as float64."""
    x = np.asarray(a, dtype=float)
    if x.ndim == 1:
        x = x.reshape(-1, 1)
    if x.ndim != 2:
        raise ValueError(f"{what}: expected a 1-D array or a samples x columns 2-D array, "
                         f"got {x.ndim} dimensions")
    return np.asfortranarray(x)


def identify_n4sid(data, *, input: str = "torque_Nm", outputs: Optional[Sequence[str]] = None,
                   order: int = 0, max_order: int = 10, horizon: int = 0,
                   estimate_d: bool = False, enforce_stability: bool = False, estimate=None,
                   validate=None, ts: Optional[float] = None,
                   inputs: Optional[Sequence[str]] = None) -> N4sidResult:
    """Subspace identification (PO-MOESP) of a multi-output discrete state-space model, as
    ``flexid identify n4sid``. data: a log path (outputs: its column names, default tip_m when
    the log has it, else joint_angle_rad), or (u, Y) arrays (samples x inputs, samples x
    outputs; 1-D for one column) with ts [s] (outputs/inputs then name the model's signals,
    default y1.., and input). order 0: the largest gap of the log singular values among orders
    1..max_order; horizon 0: chosen from the order and the data. estimate: (t0, t1) [s] of the
    log; validate: (t0, t1), "T0:T1", another log, or (u, Y) arrays."""
    order, max_order, horizon = int(order), int(max_order), int(horizon)
    if _is_log(data):
        if ts is not None:
            raise ValueError("ts: the sample period of a log comes from the log (or Log(ts=))")
        if inputs is not None:
            raise ValueError("inputs: a log's input is the column named by input")
        path, fmt, v_range, v_log = _log_and_validation(data, validate)
        r = _flexid._identify_n4sid_log(path, input,
                                        [] if outputs is None else [str(o) for o in outputs],
                                        _range(estimate, "estimate"), v_range, v_log, order,
                                        max_order, horizon, bool(estimate_d),
                                        bool(enforce_stability), fmt)
        return _n4sid_result(r)
    if estimate is not None:
        raise ValueError("estimate: a time range applies to a log; slice the arrays instead")
    try:
        u, y = data
    except (TypeError, ValueError):
        raise ValueError("data: a log path or a pair (u, Y) of arrays") from None
    if ts is None:
        raise ValueError("ts: the sample period [s] is required with arrays")
    u, y = _as_columns(u, "u"), _as_columns(y, "Y")
    u_val = y_val = None
    if validate is not None:
        try:
            u_val, y_val = validate
        except (TypeError, ValueError):
            raise ValueError("validate: a pair (u, Y) of arrays with array data") from None
        u_val, y_val = _as_columns(u_val, "validate u"), _as_columns(y_val, "validate Y")
    in_names = [str(n) for n in inputs] if inputs is not None else (
        [input] if u.shape[1] == 1 else [f"u{i + 1}" for i in range(u.shape[1])])
    out_names = ([str(n) for n in outputs] if outputs is not None
                 else [f"y{i + 1}" for i in range(y.shape[1])])
    r = _flexid._identify_n4sid_arrays(u, y, float(ts), u_val, y_val, order, max_order, horizon,
                                       bool(estimate_d), bool(enforce_stability), in_names,
                                       out_names)
    return _n4sid_result(r)


def greybox(log: Union[PathLike, Log], *, method: str = "sg-oe", oe_structure: str = "beam",
            half_window: int = 15, iv_iterations: int = 3, coulomb: bool = False,
            preset: Optional[str] = None, params: Optional[PathLike] = None) -> FitResult:
    """Grey-box M, C, K (seed sec. 4.3) from a log with joint_angle_rad, torque_Nm and gauges,
    as ``flexid greybox``: a continuous state-space model with outputs tip, hub, gauges."""
    path, fmt = _log_source(log)
    r = _flexid._greybox(path, method, oe_structure, int(half_window),
                         int(iv_iterations), bool(coulomb), preset or "",
                         "" if params is None else os.fspath(params), fmt)
    return _fit_result(r)


@dataclass
class ValidationResult:
    """What ``flexid validate`` reports: simulation and k-step prediction fits (percent, how
    started), the residual tests, the simulated and predicted outputs."""
    simulation: Fit
    prediction: Fit
    residuals: ResidualTest
    simulated: np.ndarray
    predicted: np.ndarray
    initial_condition: str
    x0: np.ndarray
    warnings: List[str]
    text: str = field(repr=False)

    @property
    def simulation_fit_percent(self) -> float:
        return self.simulation.percent

    @property
    def prediction_fit_percent(self) -> float:
        return self.prediction.percent

    def report(self) -> str:
        """The lines ``flexid validate`` prints after its model and data lines."""
        return self.text


def validate(model: Union[ModelFile, PathLike], data, *, input: Optional[str] = None,
             output: Optional[str] = None, range=None, horizon: int = 1,
             initial_condition: str = "estimate", ts: Optional[float] = None) -> ValidationResult:
    """Fits and residual tests of a model (a ModelFile or a file) on a log, as
    ``flexid validate`` (input/output default to the model's; range: (t0, t1) [s]), or on
    arrays: data = (u, y) with ts [s] (output picks the model's output, a log column name)."""
    m, where = _as_model(model)
    if _is_log(data):
        if ts is not None:
            raise ValueError("ts: the sample period of a log comes from the log (or Log(ts=))")
        path, fmt = _log_source(data)
        v = _flexid._validate(m, path, input or "", output or "",
                              _range(range, "range"), int(horizon), initial_condition, where,
                              fmt)
    else:
        if range is not None or input is not None:
            raise ValueError("range and input apply to a log; slice or choose the arrays instead")
        try:
            u, y = data
        except (TypeError, ValueError):
            raise ValueError("data: a log path or a pair (u, y) of 1-D arrays") from None
        if ts is None:
            raise ValueError("ts: the sample period [s] is required with arrays")
        v = _flexid._validate_arrays(m, np.ascontiguousarray(u, dtype=float).ravel(),
                                     np.ascontiguousarray(y, dtype=float).ravel(), float(ts),
                                     output or "", int(horizon), initial_condition, where)
    return ValidationResult(v.simulation, v.prediction, v.residuals, v.simulated, v.predicted,
                            v.initial_condition, v.x0, list(v.warnings), v.report())


# ---------------------------------------------------------------------------------------------
# Design and simulation.


@dataclass
class DesignResult:
    """A designed controller (``controller.save(path)`` writes what ``flexid design --out``
    writes), when its motion ends, the design's figures and the conversion notes."""
    kind: str
    controller: Controller
    motion_end_s: float
    default_duration_s: float
    diagnostics: Dict[str, float]
    notes: List[str]
    rig: PhysicalParams = field(repr=False)

    def save(self, path: PathLike, overwrite: bool = False) -> None:
        self.controller.save(os.fspath(path), overwrite)


def design(kind: str, model: Union[ModelFile, PathLike, None] = None,
           options: Optional[Dict[str, Any]] = None, **more: Any) -> DesignResult:
    """A controller of a kind in controller_kinds() ("inversion", "inversion-joint", "pf-imc",
    "pf-normal") from a model (a ModelFile or a file; or options preset="ist-rig"), as
    ``flexid design KIND``. Options have the names of the command's flags (``--max-speed``:
    max_speed), their units and defaults: yf [m], tf [s], y0, ts, kp, kv, pole, joint_kp,
    joint_kv, velocity_filter_hz, seed_constraints, path, wd, speed, a1, a2, ms, q, r, k1, k2,
    max_speed, chain_pole, zd_min_decay, leader_pole, leader_horizon, leader_weight, min_speed,
    max_path_speed, elements, modes, fast_zero_ratio, cancellation_tolerance, sim_preset."""
    opts = dict(options or {})
    opts.update(more)
    m, where = (None, "") if model is None else _as_model(model)
    r = _flexid._design(kind, m, opts, where)
    return DesignResult(r.kind, r.controller, r.motion_end_s, r.default_duration_s,
                        dict(r.diagnostics), list(r.notes), r.rig)


def design_inversion(model=None, **options) -> DesignResult:
    """Stable inversion + joint PD (seed ch. 3): ``flexid design inversion``."""
    return design("inversion", model, options)


def design_inversion_joint(model=None, **options) -> DesignResult:
    """Stable inversion planned as a joint-angle reference: ``design inversion --joint-input``."""
    return design("inversion-joint", model, options)


def design_pf_imc(model=None, **options) -> DesignResult:
    """Path following with internal model control (seed sec. 4.1): ``design pf-imc``."""
    return design("pf-imc", model, options)


def design_pf_normal(model=None, **options) -> DesignResult:
    """Normal-form path following (seed sec. 4.2): ``design pf-normal``."""
    return design("pf-normal", model, options)


_LOOP_COLUMNS = ["time_s", "tip_m", "tip_ref_m", "torque_Nm", "tip_deflection_m",
                 "joint_angle_rad", "gamma"]


@dataclass
class ClosedLoopResult:
    """A controller's run on the nonlinear simulated rig and its metrics (what
    ``flexid design --simulate`` prints; control/closed_loop.hpp defines them)."""
    rms_error_m: float
    peak_error_m: float
    l2_error: float
    stationary_error_m: float
    residual_vibration_m: float
    peak_torque_n_m: float
    settling_time_s: float
    final_gamma: float
    fault: str
    motion_end_s: float
    vibration_grace_s: float
    log: Dict[str, np.ndarray] = field(repr=False)


def simulate_closed_loop(controller: Union[DesignResult, Controller, PathLike], *,
                         duration: Optional[float] = None, preset: Optional[str] = None,
                         params: Optional[PathLike] = None, motion_end_s: Optional[float] = None,
                         integrator: Optional[str] = None) -> ClosedLoopResult:
    """Runs a controller on the nonlinear simulated rig, one update per step, as
    ``flexid design ... --simulate``: a DesignResult runs on the rig its design names (the
    physical model's parameters, else sim_preset) for its default duration; a Controller or a
    controller file on preset/params (default ist-rig)."""
    if isinstance(controller, DesignResult):
        rig = controller.rig
        end = controller.motion_end_s
        length = controller.default_duration_s
        c = controller.controller
    else:
        c = controller if isinstance(controller, Controller) else load_controller(
            os.fspath(controller))
        rig, end, length = None, 0.0, 5.0
    if preset is not None or params is not None or rig is None:
        rig = physical_params(preset or "ist-rig", params)
    if motion_end_s is not None:
        end = float(motion_end_s)
    if duration is not None:
        length = float(duration)
    r = _flexid._closed_loop(c, rig, length, end, integrator or "")
    log = np.asarray(r.log)
    return ClosedLoopResult(r.rms_error_m, r.peak_error_m, r.l2_error, r.stationary_error_m,
                            r.residual_vibration_m, r.peak_torque_n_m, r.settling_time_s,
                            r.final_gamma, r.fault, r.motion_end_s, r.vibration_grace_s,
                            {n: np.array(log[:, i]) for i, n in enumerate(_LOOP_COLUMNS)
                             if i < log.shape[1]})


@dataclass
class SimulationResult:
    """An experiment on the simulated rig (``flexid simulate``): its summary and the log."""
    samples: int
    max_abs_tip_deflection_m: float
    max_abs_torque_n_m: float
    saturated_samples: int
    wall_time_s: float
    path: Optional[str]
    log: Dict[str, np.ndarray] = field(repr=False)


def simulate(input: str, duration: float, out: Optional[PathLike] = None, *,
             preset: str = "ist-rig", params: Optional[PathLike] = None, ts: float = 1e-3,
             elements: int = 1, seed: int = 1, velocity_filter_hz: float = 200.0,
             integrator: Optional[str] = None, force: bool = False) -> SimulationResult:
    """Runs an experiment on the simulated IST rig, as ``flexid simulate --input INPUT
    --duration DURATION --out OUT``; the log (and its sidecar) is written to out, or to a
    temporary file that is removed when out is None."""
    with tempfile.TemporaryDirectory(prefix="flexid-simulate-") as tmp:
        path = os.fspath(out) if out is not None else os.path.join(tmp, "simulation.csv")
        try:
            s = _flexid._simulate(input, float(duration), path, preset,
                                  "" if params is None else os.fspath(params), float(ts),
                                  int(elements), int(seed), float(velocity_filter_hz),
                                  integrator or "", bool(force))
        except RuntimeError as e:
            raise RuntimeError(str(e).replace("--force", "force=True")) from None
        log = read_log(path)
    return SimulationResult(s["samples"], s["max_abs_tip_deflection_m"],
                            s["max_abs_torque_n_m"], s["saturated_samples"], s["wall_time_s"],
                            None if out is None else os.fspath(out), log)


# ---------------------------------------------------------------------------------------------
# Frequency domain and uncertainty (docs/identification.md).


@dataclass
class Frf:
    """A nonparametric frequency response (``flexid frf``): one column per output."""
    frequency_hz: np.ndarray
    response: np.ndarray   # complex, bins x outputs
    coherence: np.ndarray
    std_dev: np.ndarray    # of |G|
    method: str
    averages: int
    outputs: List[str]
    reference: str         # the instrument column, or "none"
    sample_period_s: float
    warnings: List[str]


def _record(data, ts: Optional[float]) -> Tuple[np.ndarray, np.ndarray]:
    """(u, Y) arrays of a record: u 1-D, Y samples x outputs; ts required."""
    try:
        u, y = data
    except (TypeError, ValueError):
        raise ValueError("data: a log path or a pair (u, Y) of arrays") from None
    if ts is None:
        raise ValueError("ts: the sample period [s] is required with arrays")
    return np.asarray(u, dtype=float).reshape(-1), _as_columns(y, "Y")


def frf(data, *, input: str = "torque_Nm", outputs: Optional[Sequence[str]] = None,
        reference: Optional[str] = "auto", method: str = "welch", segment: int = 0,
        overlap: float = 0.5, window: str = "hann", estimator: str = "h1", period: int = 0,
        skip_periods: int = 1, lpm_degree: int = 2, ts: Optional[float] = None) -> Frf:
    """The frequency response input -> outputs, as ``flexid frf``: method welch (H1/H2,
    segment, overlap, window), lpm or lrm (local polynomial / rational over the whole record);
    period > 0: a multisine's periods averaged. data: a log path or Log (reference "auto": the
    joint reference when the log was recorded under the PD joint loop, None: none), or (u, Y)
    arrays with ts [s] (reference: None or an array)."""
    args = (method, int(segment), float(overlap), window, estimator, int(period),
            int(skip_periods), int(lpm_degree))
    if _is_log(data):
        if ts is not None:
            raise ValueError("ts: the sample period of a log comes from the log (or Log(ts=))")
        path, fmt = _log_source(data)
        e, ref, outs, period_s = _flexid._frf_log(
            path, input, [] if outputs is None else [str(o) for o in outputs],
            "none" if reference is None else str(reference), *args, fmt)
    else:
        u, y = _record(data, ts)
        r = None
        if reference is not None and not isinstance(reference, str):
            r = np.asarray(reference, dtype=float).reshape(-1)
        elif isinstance(reference, str) and reference not in ("auto", "none"):
            raise ValueError("reference: with arrays, an array (or None)")
        e = _flexid._frf(u, y, float(ts), r, *args)
        ref = "none" if r is None else "reference"
        outs = ([str(o) for o in outputs] if outputs is not None
                else [f"y{i + 1}" for i in range(y.shape[1])])
        period_s = float(ts)
    return Frf(np.array(e.frequency_hz), np.array(e.response), np.array(e.coherence),
               np.array(e.std_dev), e.method, e.averages, list(outs), ref, period_s,
               list(e.warnings))


@dataclass
class Mode:
    """A structural mode (``flexid frf --modes``): medians over the stable orders."""
    frequency_hz: float
    damping_ratio: float
    frequency_spread_hz: float
    damping_spread: float
    stable_orders: int
    residues: np.ndarray
    shape: np.ndarray
    complexity: float


def _mode(m) -> Mode:
    return Mode(m.frequency_hz, m.damping_ratio, m.frequency_spread_hz, m.damping_spread,
                m.stable_orders, np.array(m.residues), np.array(m.shape), m.complexity)


def modes(data, *, count: int = 0, band: Optional[Tuple[float, float]] = None,
          max_order: int = 40, min_coherence: float = 0.0, ts: Optional[float] = None,
          **frf_options: Any) -> List[Mode]:
    """Natural frequencies, damping ratios and mode shapes by LSCF with a stabilization
    diagram (``flexid frf --modes``). data: an Frf, a log or Log (its FRF by frf(**frf_options),
    default the local rational method), or (u, Y) arrays with ts, fitted on the whole record's
    spectrum. count 0: every persistent mode; band: (f0, f1) [Hz]."""
    lo, hi = (0.0, 0.0) if band is None else (float(band[0]), float(band[1]))
    if not isinstance(data, Frf) and not _is_log(data):
        if frf_options:
            raise ValueError("frf options apply to a log, not to arrays")
        u, y = _record(data, ts)
        fit = _flexid._modes_from_record(u, y, float(ts), lo, hi, int(count), int(max_order))
        return [_mode(m) for m in fit.modes]
    e = data if isinstance(data, Frf) else frf(data, **{"method": "lrm", **frf_options})
    fit = _flexid._modes_from_frf(e.frequency_hz, e.response, e.std_dev, e.coherence,
                                  e.sample_period_s, float(min_coherence), lo, hi, int(count),
                                  int(max_order))
    return [_mode(m) for m in fit.modes]


@dataclass
class TfestResult:
    """A continuous transfer function fitted to an FRF (``flexid identify tfest``)."""
    model: ModelFile
    num: np.ndarray
    den: np.ndarray
    poles: np.ndarray
    zeros: np.ndarray
    frequency_hz: List[float]
    damping_ratio: List[float]
    frequency_std_hz: List[float]
    damping_std: List[float]
    fit_percent: float
    start: str
    warnings: List[str]

    def save(self, path: PathLike, overwrite: bool = False) -> None:
        save_model(self.model, path, overwrite)


def identify_tfest(data, *, poles: int = 4, zeros: int = 2, integrators: int = 0,
                   output: Optional[str] = None, band: Optional[Tuple[float, float]] = None,
                   min_coherence: float = 0.0, **frf_options: Any) -> TfestResult:
    """tfest: N(s) / (s^k D(s)) fitted to an FRF by weighted nonlinear least squares, started
    from the LSCF modes. data: an Frf, or a log / Log whose FRF frf(**frf_options) makes (default
    the local rational method). output: the FRF column fitted (default the first)."""
    e = data if isinstance(data, Frf) else frf(data, **{"method": "lrm", **frf_options})
    j = 0 if output is None else e.outputs.index(output) if output in e.outputs else -1
    if j < 0:
        raise ValueError(f"output: '{output}' is not among the FRF's outputs {e.outputs}")
    lo, hi = (0.0, 0.0) if band is None else (float(band[0]), float(band[1]))
    fit, model = _flexid._tfest(e.frequency_hz, e.response, e.std_dev, e.coherence,
                                e.sample_period_s, float(min_coherence), lo, hi, int(poles),
                                int(zeros), int(integrators), j,
                                frf_options.get("input", "torque_Nm"), e.outputs[j])
    return TfestResult(model, np.array(fit.num), np.array(fit.den), np.array(fit.poles),
                       np.array(fit.zeros), list(fit.frequency_hz), list(fit.damping_ratio),
                       list(fit.frequency_std_hz), list(fit.damping_std), fit.fit_percent,
                       fit.start, list(fit.warnings))


@dataclass
class ResponseBand:
    """The frequency response of an identified polynomial model with its first-order +-1
    sigma from the parameter covariance (the band ``report model`` draws)."""
    frequency_hz: np.ndarray
    response: np.ndarray
    magnitude_db: np.ndarray
    phase_deg: np.ndarray
    magnitude_db_std: np.ndarray
    phase_deg_std: np.ndarray


def response_band(model: Union[ModelFile, PathLike], frequency_hz) -> ResponseBand:
    """G = B/(A F) of a polynomial model file (identify arx|armax|oe) at the frequencies [Hz]
    (0 .. Nyquist), with the +-1 sigma of |G| in dB and of the phase in degrees."""
    m, where = _as_model(model)
    b = _flexid._response_band(m, np.asarray(frequency_hz, dtype=float).reshape(-1), where)
    return ResponseBand(np.array(b.frequency_hz), np.array(b.response), np.array(b.magnitude_db),
                        np.array(b.phase_deg), np.array(b.magnitude_db_std),
                        np.array(b.phase_deg_std))


@dataclass
class RootConfidence:
    """A pole or zero with the first-order covariance of (Re, Im)."""
    value: complex
    covariance: np.ndarray
    modulus_std: float
    angle_std: float


def pole_zero_confidence(model: Union[ModelFile, PathLike], plane: str = "z"
                         ) -> Tuple[List[RootConfidence], List[RootConfidence]]:
    """(poles, zeros) of a polynomial model file with their covariance; plane "s" maps them
    by the file's continuous method (Tustin, with its prewarp, or ZOH)."""
    m, where = _as_model(model)
    p, z = _flexid._pole_zero_confidence(m, plane, where)
    conv = lambda r: RootConfidence(complex(r.value), np.array(r.covariance),  # noqa: E731
                                    r.modulus_std, r.angle_std)
    return [conv(r) for r in p], [conv(r) for r in z]


@dataclass
class DesignUncertainty:
    """``flexid design inversion --uncertainty N``: the plan on N models drawn from the
    identified covariance. Arrays are per table sample; unstable_zeros: (value [rad/s],
    first-order covariance of (Re, Im), sampled Re std, sampled Im std, designs matched)."""
    signal: str
    time_s: np.ndarray
    nominal: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    p2_5: np.ndarray
    p97_5: np.ndarray
    min: np.ndarray
    max: np.ndarray
    nominal_peak: float
    peak_mean: float
    peak_std: float
    samples: int
    designed: int
    changed_unstable_zero_count: int
    unstable_zeros: List[Tuple[complex, np.ndarray, float, float, int]]
    failures: List[str]


def design_uncertainty(model: Union[ModelFile, PathLike], samples: int = 200, seed: int = 1,
                       kind: str = "inversion", **options: Any) -> DesignUncertainty:
    """The stable-inversion plan's uncertainty (kind inversion or inversion-joint; options as
    design()) on `samples` models drawn from the model file's parameter covariance."""
    m, where = _as_model(model)
    u = _flexid._design_uncertainty(kind, m, dict(options), where, int(samples), int(seed))
    zs = [(complex(z.value), np.array(z.covariance), z.sampled_re_std, z.sampled_im_std,
           z.sampled) for z in u.unstable_zeros]
    return DesignUncertainty(u.signal, np.array(u.time_s), np.array(u.nominal), np.array(u.mean),
                             np.array(u.std), np.array(u.p2_5), np.array(u.p97_5),
                             np.array(u.min), np.array(u.max), u.nominal_peak, u.peak_mean,
                             u.peak_std, u.samples, u.designed, u.changed_unstable_zero_count,
                             zs, list(u.failures))
