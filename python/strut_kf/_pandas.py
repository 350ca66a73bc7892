"""pandas in and out (the optional ``strut_kf[pandas]`` extra): the conversions behind
:meth:`Run.to_pandas`, :meth:`Run.from_pandas` and :meth:`FuseResult.to_pandas`.

Conversion only. pandas is imported when one of these is called, never by ``import
strut_kf``. Timestamps stay int64 nanoseconds in a ``t_ns`` column; the index is the time since
the run's start (``timedelta64[ns]``), or with ``absolute=True`` the absolute time
(``datetime64[ns]``, for runs stamped in epoch time such as ROS 2 bags). The run's start is in
``DataFrame.attrs["start_ns"]``.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any, Mapping, Optional

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from strut_kf._native import FuseResult, Run


def _pandas() -> Any:
    try:
        return importlib.import_module("pandas")
    except ImportError as e:  # pragma: no cover - exercised only without pandas
        raise ImportError(
            "this needs pandas, an optional dependency: pip install 'strut_kf[pandas]'"
        ) from e


def _index(pd: Any, t_ns: NDArray[np.int64], start_ns: int, absolute: bool) -> Any:
    t = np.asarray(t_ns, dtype=np.int64)
    if absolute:
        return pd.DatetimeIndex(t.view("datetime64[ns]"), name="time")
    return pd.TimedeltaIndex((t - np.int64(start_ns)).view("timedelta64[ns]"), name="time")


def _frame(pd: Any, columns: Mapping[str, Any], start_ns: int, absolute: bool,
           attrs: Mapping[str, object]) -> Any:
    cols = {k: np.asarray(v) for k, v in columns.items() if v is not None}
    df = pd.DataFrame(cols, index=_index(pd, cols["t_ns"], start_ns, absolute))
    df.attrs.update(attrs)
    df.attrs["start_ns"] = start_ns
    return df


def run_to_pandas(run: "Run", absolute: bool = False) -> dict[str, Any]:
    """:meth:`Run.to_pandas`: one DataFrame per stream of ``run``."""
    pd = _pandas()
    start = run.start_ns or 0
    attrs = {"strut": run.strut, "metadata": dict(run.metadata)}
    out = {
        "accel": _frame(pd, {"t_ns": run.accel_t_ns, "accel_mps2": run.accel_mps2,
                             "valid": run.accel_valid,
                             "temperature_c": run.accel_temperature_c},
                        start, absolute, attrs),
        "encoder": _frame(pd, {"t_ns": run.encoder_t_ns, "position_m": run.encoder_position_m,
                               "valid": run.encoder_valid, "count": run.encoder_count},
                          start, absolute, attrs),
    }
    if run.reference_t_ns is not None:
        out["reference"] = _frame(pd, {"t_ns": run.reference_t_ns,
                                       "position_m": run.reference_position_m,
                                       "valid": run.reference_valid}, start, absolute, attrs)
    if run.truth_t_ns is not None:
        out["truth"] = _frame(pd, {"t_ns": run.truth_t_ns, "position_m": run.truth_position_m,
                                   "velocity_mps": run.truth_velocity_mps,
                                   "accel_mps2": run.truth_accel_mps2}, start, absolute, attrs)
    return out


def _times(pd: Any, df: Any) -> NDArray[np.int64]:
    """A DataFrame's int64 ns timestamps: its ``t_ns`` column, else its index."""
    if "t_ns" in df.columns:
        t: NDArray[np.int64] = np.asarray(df["t_ns"])  # from_arrays checks the dtype
        return t
    idx = df.index
    if isinstance(idx, (pd.DatetimeIndex, pd.TimedeltaIndex)):
        t = np.asarray(idx.as_unit("ns").asi8, dtype=np.int64)
        if isinstance(idx, pd.TimedeltaIndex):
            t = t + np.int64(int(df.attrs.get("start_ns", 0)))
        return t
    raise KeyError("a DataFrame of a run needs a t_ns column or a datetime64/timedelta64 index")


def _col(df: Any, name: str) -> Optional[NDArray[Any]]:
    return np.asarray(df[name]) if df is not None and name in df.columns else None


def run_from_pandas(accel: Any, encoder: Any = None, reference: Any = None, truth: Any = None,
                    metadata: Optional[Mapping[str, str]] = None,
                    strut: Optional[str] = None) -> "Run":
    """:meth:`Run.from_pandas`: the inverse of :func:`run_to_pandas`."""
    from strut_kf._native import Run

    pd = _pandas()
    if isinstance(accel, Mapping):
        if encoder is not None or reference is not None or truth is not None:
            raise TypeError("Run.from_pandas takes the dict of to_pandas() alone")
        frames = accel
        accel, encoder = frames["accel"], frames["encoder"]
        reference, truth = frames.get("reference"), frames.get("truth")
    if encoder is None:
        raise TypeError("Run.from_pandas needs the accel and the encoder DataFrames")
    if metadata is None:
        metadata = accel.attrs.get("metadata")
    if strut is None:
        strut = str(accel.attrs.get("strut", "strut"))
    kw: dict[str, Any] = {}
    if reference is not None:
        kw.update(reference_t_ns=_times(pd, reference),
                  reference_position_m=np.asarray(reference["position_m"]),
                  reference_valid=_col(reference, "valid"))
    if truth is not None:
        kw.update(truth_t_ns=_times(pd, truth),
                  truth_position_m=np.asarray(truth["position_m"]),
                  truth_velocity_mps=np.asarray(truth["velocity_mps"]),
                  truth_accel_mps2=np.asarray(truth["accel_mps2"]))
    return Run.from_arrays(
        _times(pd, accel), np.asarray(accel["accel_mps2"]),
        _times(pd, encoder), np.asarray(encoder["position_m"]),
        accel_valid=_col(accel, "valid"), encoder_valid=_col(encoder, "valid"),
        encoder_count=_col(encoder, "count"),
        accel_temperature_c=_col(accel, "temperature_c"),
        metadata=dict(metadata) if metadata is not None else None, strut=strut, **kw)


def result_to_pandas(result: "FuseResult", absolute: bool = False) -> Any:
    """:meth:`FuseResult.to_pandas`: the estimate columns as one DataFrame."""
    pd = _pandas()
    start = result.start_ns or 0
    return _frame(pd, result.estimates, start, absolute, {"report": result.report})
