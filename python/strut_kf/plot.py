"""Figures of the paper on the digital twin (matplotlib, an optional extra: ``strut-kf[plot]``).

Each function returns the matplotlib ``Figure``; with ``path=`` it also saves it as PNG. The
non-interactive Agg backend is used, so no display is needed. matplotlib is imported only when
a function is called; without it the call raises ``ImportError`` saying what to install.

- :func:`fig6`: raw inertial position, KF estimate and laser reference against time (Fig. 6).
- :func:`fig7`: the velocity estimate for Q(0) = 100², 1², 0.01² with the true velocity (Fig. 7).
- :func:`allan`: Allan deviation of the accelerometer, log-log, with the noise-term lines.
- :func:`error_histograms`: histograms of the position and velocity errors of the estimate.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any, Callable, Mapping, Optional, Sequence, Union

import numpy as np

from strut_kf._native import (
    FuseResult,
    Run,
    allan_analysis,
    fuse,
    inertial_only,
    precorrect,
    q_sweep,
    reference_errors,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["allan", "error_histograms", "fig6", "fig7"]

_PathLike = Union[str, "os.PathLike[str]"]
# A fuse() result, or a dict of its columns (what fuse returned before FuseResult).
_Estimates = Union[FuseResult, Mapping[str, Any]]


def _figure(nrows: int = 1, ncols: int = 1, **kw: Any) -> tuple[Figure, Any]:
    try:
        from matplotlib.figure import Figure
    except ImportError as e:  # pragma: no cover - exercised only without matplotlib
        raise ImportError(
            "strut_kf.plot needs matplotlib: pip install 'strut-kf[plot]' (or matplotlib)"
        ) from e
    # A bare Figure draws with the Agg canvas: no pyplot, no display, no global state.
    fig = Figure(figsize=kw.pop("figsize", (8.0, 4.5)), layout="constrained")
    axes = fig.subplots(nrows, ncols, **kw)
    return fig, axes


def _save(fig: Figure, path: Optional[_PathLike]) -> Figure:
    if path is not None:
        fig.savefig(os.fspath(path), format="png", dpi=110)
    return fig


def _t_s(t_ns: np.ndarray, t0_ns: int) -> np.ndarray:
    return (np.asarray(t_ns, dtype=np.int64) - t0_ns) * 1e-9


def _cols(est: _Estimates) -> Mapping[str, Any]:
    """The estimate columns of a :func:`strut_kf.fuse` result."""
    return est.estimates if isinstance(est, FuseResult) else est


def _label(est: _Estimates, default: str = "KF") -> str:
    """The configuration a :func:`strut_kf.fuse` result ran with (``auto``, ``paper``, a file)."""
    report = est.report if isinstance(est, FuseResult) else est.get("report")
    return str(report["config"]) if isinstance(report, dict) and "config" in report else default


def _errors(run: Run, est: Mapping[str, Any], column: str) -> np.ndarray:
    """``est[column] − reference`` by the project's one interpolator (NaN where not comparable)."""
    assert run.reference_t_ns is not None and run.reference_position_m is not None
    return reference_errors(
        est["t_ns"], est[column], run.reference_t_ns, run.reference_position_m,
        ref_valid=run.reference_valid,
    )


def fig6(
    run: Run,
    estimates: Optional[_Estimates] = None,
    *,
    raw_inertial: bool = True,
    path: Optional[_PathLike] = None,
) -> Figure:
    """Fig. 6: raw inertial position, the KF estimate and the laser reference against time, and
    the estimate's error against the laser with its reported ±2σ band (about the mean error), so
    that one can see whether ``sigma_position_m`` is honest.

    ``estimates`` is a :func:`strut_kf.fuse` result (default: ``fuse(run)``, ``auto``); the
    legend names its configuration. The y-limits follow the reference (the raw inertial
    position drifts off the axes rather than flattening the others); ``raw_inertial=False``
    leaves it out.
    """
    result = fuse(run) if estimates is None else estimates
    est = _cols(result)
    t0 = int(run.accel_t_ns[0]) if run.accel_t_ns.size else 0
    fig, (ax, ax_err) = _figure(2, 1, sharex=True, figsize=(8.0, 6.0))
    if raw_inertial:
        raw = inertial_only(run)
        raw_mm = np.asarray(raw["position_m"], dtype=np.float64) * 1e3
        ax.plot(_t_s(raw["t_ns"], t0), raw_mm, label="raw inertial", lw=1)
    t = _t_s(est["t_ns"], t0)
    ax.plot(t, est["position_m"] * 1e3, label=f"KF estimate ({_label(result)})", lw=1)
    if run.reference_t_ns is not None and run.reference_position_m is not None:
        ref_t = run.reference_t_ns
        ref_mm = run.reference_position_m * 1e3
        ax.plot(_t_s(ref_t, t0), ref_mm, "--", label="laser reference", lw=1)
        lo, hi = float(np.nanmin(ref_mm)), float(np.nanmax(ref_mm))
        pad = 0.1 * max(hi - lo, 1e-3)
        ax.set_ylim(lo - pad, hi + pad)
        err = _errors(run, est, "position_m")
        ok = np.isfinite(err)
        ax_err.plot(t, err * 1e6, lw=0.8, label="error")
        if ok.any():
            mean = float(np.mean(err[ok]))
            two_sigma = 2.0 * np.asarray(est["sigma_position_m"])
            ax_err.fill_between(
                t, (mean - two_sigma) * 1e6, (mean + two_sigma) * 1e6, where=ok, alpha=0.25,
                color="tab:orange", label="±2σ reported (about the mean error)",
            )
            inside = float(np.mean(np.abs(err[ok] - mean) <= two_sigma[ok]))
            ax_err.set_title(f"{100.0 * inside:.1f} % of the errors within ±2σ", fontsize="small")
            ax_err.legend(loc="best", fontsize="small")
    ax.set_ylabel("strut extension (mm)")
    ax.set_title("Fig. 6: position — raw inertial, Kalman filter, laser")
    ax.legend(loc="best")
    ax_err.set_ylabel("KF − laser (µm)")
    ax_err.set_xlabel("time (s)")
    return _save(fig, path)


def fig7(
    run: Run,
    q0s: Sequence[float] = (1e4, 1.0, 1e-4),
    *,
    path: Optional[_PathLike] = None,
) -> Figure:
    """Fig. 7: the paper's filter's velocity for each ``Q(0)`` of ``q0s`` (m²/s⁴; the paper's
    100², 1², 0.01² by default), with the true velocity. Needs a run with truth."""
    sw = q_sweep(run, list(q0s))
    t = _t_s(sw["t_ns"], int(sw["t_ns"][0]) if sw["t_ns"].size else 0)
    fig, ax = _figure()
    n = min(t.size, sw["velocity_mps"].shape[1])
    for q0, v in zip(sw["q0s"], sw["velocity_mps"]):
        ax.plot(t[:n], v[:n] * 1e3, lw=0.8, label=f"Q(0) = {np.sqrt(q0):g}²")
    ax.plot(t, sw["true_velocity_mps"] * 1e3, "k--", lw=1, label="truth")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("velocity (mm/s)")
    ax.set_title("Fig. 7: velocity estimate for different Q")
    ax.legend(loc="best")
    return _save(fig, path)


def allan(
    samples: Union[Run, np.ndarray],
    rate_hz: Optional[float] = None,
    *,
    path: Optional[_PathLike] = None,
) -> Figure:
    """Overlapping Allan deviation, log-log, with the IEEE Std 952 noise-term lines
    (velocity random walk slope −½ through τ = 1 s, bias instability flat at 0.664·B,
    rate random walk slope +½ through τ = 3 s) of :func:`strut_kf.allan_analysis`.

    ``samples`` is an accelerometer series (m/s²) with its ``rate_hz``, or a ``Run`` (its
    valid samples; the rate from the median sample interval).
    """
    if isinstance(samples, Run):
        ok = samples.accel_valid
        x = samples.accel_mps2[ok]
        if rate_hz is None:
            rate_hz = 1e9 / float(np.median(np.diff(samples.accel_t_ns.astype(np.int64))))
    else:
        x = np.asarray(samples, dtype=float)
    if rate_hz is None:
        raise TypeError("allan() needs rate_hz with a sample array")
    res = allan_analysis(x, rate_hz)
    taus, adev = np.asarray(res["taus"]), np.asarray(res["adev"])
    fig, ax = _figure()
    ax.loglog(taus, adev, "o-", ms=3, label="Allan deviation")
    terms: dict[str, Any] = res["terms"]  # type: ignore[assignment]
    line: dict[str, Callable[[float], Any]] = {
        "velocity_random_walk": lambda v: v / np.sqrt(taus),
        "bias_instability": lambda v: np.full_like(taus, 0.664 * v),
        "rate_random_walk": lambda v: v * np.sqrt(taus / 3.0),
    }
    for name, f in line.items():
        term = terms.get(name)
        if term is not None:
            ax.loglog(taus, f(term["value"]), "--", lw=1,
                      label=f"{name.replace('_', ' ')} {term['value']:.3g} {term['unit']}")
    ax.set_xlabel("τ (s)")
    ax.set_ylabel("σ(τ) (m/s²)")
    ax.set_title("Allan deviation of the accelerometer")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return _save(fig, path)


def error_histograms(
    run: Run,
    estimates: Optional[_Estimates] = None,
    *,
    bins: int = 60,
    path: Optional[_PathLike] = None,
) -> Figure:
    """Histograms of the position error against the laser reference (µm) and of the velocity
    error against the truth (mm/s) of ``estimates`` (default ``fuse(run)``, ``auto``); the
    pre-corrected paper filter's errors are drawn beside them for comparison."""
    result = fuse(run) if estimates is None else estimates
    est = _cols(result)
    pre = fuse(precorrect(run)[0], config="paper").estimates
    fig, (ax_p, ax_v) = _figure(1, 2, figsize=(9.0, 4.0))
    t = est["t_ns"].astype(float)
    if run.reference_t_ns is not None:
        e_est, e_pre = _errors(run, est, "position_m"), _errors(run, pre, "position_m")
        ax_p.hist(e_est[np.isfinite(e_est)] * 1e6, bins=bins, alpha=0.6, label=_label(result))
        ax_p.hist(e_pre[np.isfinite(e_pre)] * 1e6, bins=bins, alpha=0.6,
                  label="paper, pre-corrected")
        ax_p.legend(loc="best")
    ax_p.set_xlabel("position error (µm)")
    ax_p.set_ylabel("samples")
    if run.truth_t_ns is not None and run.truth_velocity_mps is not None:
        tv = np.interp(np.asarray(t, dtype=np.float64), run.truth_t_ns.astype(float),
                       run.truth_velocity_mps)
        ax_v.hist((est["velocity_mps"] - tv) * 1e3, bins=bins, alpha=0.6, label=_label(result))
        ax_v.hist((pre["velocity_mps"] - tv) * 1e3, bins=bins, alpha=0.6,
                  label="paper, pre-corrected")
        ax_v.legend(loc="best")
    ax_v.set_xlabel("velocity error (mm/s)")
    fig.suptitle("Error histograms")
    return _save(fig, path)
