"""Figures of the paper on the digital twin (matplotlib, an optional extra: ``strut-kf[plot]``).

Each function returns the matplotlib ``Figure``; with ``path=`` it also saves it as PNG, and
with ``ax=`` it draws into axes you made (a notebook's subplot grid) and returns their figure.
Without ``ax`` a bare ``Figure`` is drawn on the non-interactive Agg canvas, so no display is
needed. matplotlib is imported only when a function is called; without it the call raises
``ImportError`` saying what to install.

- :func:`fig6`: raw inertial position, KF estimate and laser reference against time, and the
  error with its ±2σ band (Fig. 6).
- :func:`fig7`: the velocity estimate for Q(0) = 100², 1², 0.01² m²/s⁴ with the true velocity
  (Fig. 7).
- :func:`allan`: Allan deviation of the accelerometer at rest, log-log, with error bars and the
  noise-term lines.
- :func:`error_histograms`: histograms of the position and velocity errors of two methods
  (forward against smoothed, or against the paper's filter), clipped to the bulk.
- :func:`pose_error`: a hexapod's tool-point position (µm) and orientation (µrad) error
  against the true pose over time, FK of the fused legs against FK of the encoders alone.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any, Callable, Mapping, Optional, Sequence, Union

import numpy as np

from strut_kf._native import (
    FuseResult,
    HexapodRun,
    Run,
    allan_analysis,
    fuse,
    inertial_only,
    precorrect,
    q_sweep,
    reference_errors,
    rest_segments,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["allan", "error_histograms", "fig6", "fig7", "pose_error"]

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


def _axes(ax: Any, n: int, **kw: Any) -> tuple[Figure, list[Any]]:
    """The figure and ``n`` axes to draw in: the caller's ``ax`` (one Axes, or a sequence of
    them; fewer than ``n`` leaves the last panels out), else a new figure of ``n`` rows."""
    if ax is None:
        fig, axes = _figure(n, 1, **kw)
        return fig, list(np.atleast_1d(axes))
    axes = list(np.atleast_1d(np.asarray(ax, dtype=object)))
    return axes[0].figure, axes[:n]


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
    ax: Union[Axes, Sequence[Axes], None] = None,
    path: Optional[_PathLike] = None,
) -> Figure:
    """Fig. 6: raw inertial position, the KF estimate and the laser reference against time, and
    the estimate's error against the laser with its reported ±2σ band (about the mean error), so
    that one can see whether ``sigma_position_m`` is honest.

    ``estimates`` is a :func:`strut_kf.fuse` result (default: ``fuse(run)``, ``auto``); the
    legend names its configuration. The y-limits follow the reference (the raw inertial
    position drifts off the axes rather than flattening the others); ``raw_inertial=False``
    leaves it out. ``ax``: one Axes (the position panel only) or two (position, error).
    """
    result = fuse(run) if estimates is None else estimates
    est = _cols(result)
    t0 = int(run.accel_t_ns[0]) if run.accel_t_ns.size else 0
    fig, axes = _axes(ax, 2, sharex=True, figsize=(8.0, 6.0))
    pos_ax = axes[0]
    err_ax = axes[1] if len(axes) > 1 else None
    if raw_inertial:
        raw = inertial_only(run)
        raw_mm = np.asarray(raw["position_m"], dtype=np.float64) * 1e3
        pos_ax.plot(_t_s(raw["t_ns"], t0), raw_mm, label="raw inertial", lw=1, color="tab:gray")
    t = _t_s(est["t_ns"], t0)
    pos_ax.plot(t, est["position_m"] * 1e3, label=f"KF estimate ({_label(result)})", lw=1,
                color="tab:blue")
    if run.reference_t_ns is not None and run.reference_position_m is not None:
        ref_mm = run.reference_position_m * 1e3
        pos_ax.plot(_t_s(run.reference_t_ns, t0), ref_mm, "--", label="laser reference", lw=1,
                    color="black")
        lo, hi = float(np.nanmin(ref_mm)), float(np.nanmax(ref_mm))
        pad = 0.1 * max(hi - lo, 1e-3)
        pos_ax.set_ylim(lo - pad, hi + pad)
        if err_ax is not None:
            err = _errors(run, est, "position_m")
            ok = np.isfinite(err)
            err_ax.plot(t, err * 1e6, lw=0.8, label="KF − laser", color="tab:blue")
            if ok.any():
                mean = float(np.mean(err[ok]))
                two_sigma = 2.0 * np.asarray(est["sigma_position_m"])
                err_ax.fill_between(
                    t, (mean - two_sigma) * 1e6, (mean + two_sigma) * 1e6, where=ok,
                    alpha=0.25, color="tab:orange", label="±2σ reported (about the mean error)",
                )
                inside = float(np.mean(np.abs(err[ok] - mean) <= two_sigma[ok]))
                spread = float(np.max(np.abs(err[ok] - mean)))
                err_ax.set_title(
                    f"{100.0 * inside:.1f} % of the errors within ±2σ; error std "
                    f"{np.std(err[ok]) * 1e6:.3g} µm, median reported 2σ "
                    f"{np.median(two_sigma[ok]) * 1e6:.3g} µm", fontsize="small")
                # The errors set the scale (a band much wider than them fills the panel, and
                # the title gives its size), so the error curve is never flattened.
                half = 1.2 * max(spread, 1e-9) * 1e6
                err_ax.set_ylim(mean * 1e6 - half, mean * 1e6 + half)
                err_ax.legend(loc="best", fontsize="small")
    pos_ax.set_ylabel("strut extension (mm)")
    pos_ax.set_title("Fig. 6: position — raw inertial, Kalman filter, laser")
    pos_ax.legend(loc="best")
    if err_ax is not None:
        err_ax.set_ylabel("KF − laser (µm)")
        err_ax.set_xlabel("time (s)")
    else:
        pos_ax.set_xlabel("time (s)")
    return _save(fig, path)


# Line styles that stay apart in colour, in grey print and for colour-blind readers.
_STYLES = [
    {"color": "tab:blue", "ls": "-", "lw": 1.6},
    {"color": "tab:orange", "ls": "--", "lw": 1.4},
    {"color": "tab:green", "ls": ":", "lw": 1.8},
    {"color": "tab:purple", "ls": "-.", "lw": 1.4},
]


def fig7(
    run: Run,
    q0s: Sequence[float] = (1e4, 1.0, 1e-4),
    *,
    ax: Optional[Axes] = None,
    path: Optional[_PathLike] = None,
) -> Figure:
    """Fig. 7: the paper's filter's velocity for each ``Q(0)`` of ``q0s`` (m²/s⁴; the paper's
    100², 1², 0.01² by default), with the true velocity, each curve in its own colour and line
    style. Needs a run with truth."""
    sw = q_sweep(run, list(q0s))
    t = _t_s(sw["t_ns"], int(sw["t_ns"][0]) if sw["t_ns"].size else 0)
    fig, (ax_,) = _axes(ax, 1)
    n = min(t.size, sw["velocity_mps"].shape[1])
    ax_.plot(t, sw["true_velocity_mps"] * 1e3, color="black", lw=3.0, alpha=0.3, label="truth")
    for k, (q0, v) in enumerate(zip(sw["q0s"], sw["velocity_mps"])):
        style = _STYLES[k % len(_STYLES)]
        ax_.plot(t[:n], v[:n] * 1e3, label=f"Q(0) = {np.sqrt(q0):g}² = {q0:g} m²/s⁴", **style)
    ax_.set_xlabel("time (s)")
    ax_.set_ylabel("velocity (mm/s)")
    ax_.set_title("Fig. 7: velocity estimate of the paper's filter for different Q(0)")
    ax_.legend(loc="best")
    return _save(fig, path)


def allan(
    samples: Union[Run, np.ndarray],
    rate_hz: Optional[float] = None,
    *,
    ax: Optional[Axes] = None,
    path: Optional[_PathLike] = None,
) -> Figure:
    """Overlapping Allan deviation, log-log, with its 1-σ error bars (``adev_err``) and the
    IEEE Std 952 noise-term lines (velocity random walk slope −½ through τ = 1 s, bias
    instability flat at 0.664·B, rate random walk slope +½ through τ = 3 s) of
    :func:`strut_kf.allan_analysis`.

    ``samples`` is an accelerometer series (m/s²) with its ``rate_hz``, or a ``Run``: then only
    its longest segment at rest (:func:`strut_kf.rest_segments`, the encoder still) is used, so
    the motion does not bend the curve, and the rate is the median sample interval's.

    Raises:
        TypeError: an array without ``rate_hz``. ValueError: a run that never rests.
    """
    where = ""
    if isinstance(samples, Run):
        segs = rest_segments(samples)
        if not segs:
            raise ValueError("allan(run): the run never rests (encoder still within 1 µm for "
                             "±50 ms); record the rig standing still (simulate --static-s)")
        lo, hi = max(segs, key=lambda s: s[1] - s[0])
        x = samples.accel_mps2[lo:hi]
        if rate_hz is None:
            rate_hz = 1e9 / float(np.median(np.diff(samples.accel_t_ns)))
        where = f" at rest ({hi - lo} samples, {(hi - lo) / rate_hz:.1f} s)"
    else:
        x = np.asarray(samples, dtype=float)
    if rate_hz is None:
        raise TypeError("allan() needs rate_hz with a sample array")
    res = allan_analysis(x, rate_hz)
    taus, adev = np.asarray(res["taus"]), np.asarray(res["adev"])
    err = np.asarray(res["adev_err"])
    fig, (ax_,) = _axes(ax, 1)
    ax_.errorbar(taus, adev, yerr=err, fmt="o-", ms=3, capsize=2, lw=1, color="tab:blue",
                 label="Allan deviation (±1σ)")
    ax_.set_xscale("log")
    ax_.set_yscale("log")
    terms: dict[str, Any] = res["terms"]  # type: ignore[assignment]
    line: dict[str, tuple[Callable[[float], Any], str]] = {
        "velocity_random_walk": (lambda v: v / np.sqrt(taus), "tab:orange"),
        "bias_instability": (lambda v: np.full_like(taus, 0.664 * v), "tab:green"),
        "rate_random_walk": (lambda v: v * np.sqrt(taus / 3.0), "tab:red"),
    }
    for name, (f, colour) in line.items():
        term = terms.get(name)
        if term is not None:
            ax_.plot(taus, f(term["value"]), "--", lw=1, color=colour,
                     label=f"{name.replace('_', ' ')} {term['value']:.3g} {term['unit']}")
    ax_.set_xlabel("τ (s)")
    ax_.set_ylabel("σ(τ) (m/s²)")
    ax_.set_title(f"Allan deviation of the accelerometer{where}")
    ax_.grid(True, which="both", alpha=0.3)
    ax_.legend(loc="best", fontsize="small")
    return _save(fig, path)


def _clipped_hist(ax: Any, series: list[tuple[str, np.ndarray, str]], bins: int,
                  bulk: float, unit: str) -> None:
    """Histograms of ``series`` (label, values, colour) on one axis clipped to the central
    ``bulk`` fraction of all values; each label counts the values beyond the axis."""
    finite = [v[np.isfinite(v)] for _, v, _ in series]
    everything = np.concatenate(finite) if finite else np.zeros(0)
    if everything.size == 0:
        return
    tail = 50.0 * (1.0 - bulk)
    lo, hi = np.percentile(everything, [tail, 100.0 - tail])
    if not hi > lo:
        lo, hi = lo - 1.0, hi + 1.0
    edges = np.linspace(lo, hi, bins + 1)
    for (name, _, colour), v in zip(series, finite):
        out = int(np.sum((v < lo) | (v > hi)))
        label = (f"{name}: σ {np.std(v):.3g} {unit}"
                 + (f", {out} of {v.size} beyond the axis" if out else ""))
        inside = v[(v >= lo) & (v <= hi)]
        ax.hist(inside, bins=edges, histtype="stepfilled", alpha=0.35, color=colour)
        ax.hist(inside, bins=edges, histtype="step", lw=1.5, color=colour, label=label)
    ax.set_xlim(lo, hi)
    ax.legend(loc="upper right", fontsize="small")


def error_histograms(
    run: Run,
    estimates: Optional[_Estimates] = None,
    *,
    compare: str = "smoothed",
    bins: int = 60,
    bulk: float = 0.99,
    ax: Optional[Sequence[Axes]] = None,
    path: Optional[_PathLike] = None,
) -> Figure:
    """Histograms of the position error against the laser reference (µm) and of the velocity
    error against the truth (mm/s) of two methods, both through the project's one reference
    interpolator (:func:`strut_kf.reference_errors`).

    ``compare="smoothed"`` (default) draws the forward filter against its RTS smoothing, both
    from ``estimates`` (default ``fuse(run, smooth=True)``, ``auto``; a result without
    ``smoothed_*`` columns raises ``ValueError``); ``compare="paper"`` draws ``estimates`` against
    the paper's filter on the pre-corrected run. The legend names each method and its
    configuration, with its σ. The axes show the central ``bulk`` fraction of the errors (99 %),
    and each label counts the errors beyond them. ``ax``: two Axes (position, velocity).
    """
    if compare not in ("smoothed", "paper"):
        raise ValueError(f"compare must be 'smoothed' or 'paper', got {compare!r}")
    if estimates is None:
        estimates = fuse(run, smooth=compare == "smoothed")
    est = _cols(estimates)
    name = _label(estimates)
    if compare == "smoothed":
        if "smoothed_position_m" not in est:
            raise ValueError("error_histograms(compare='smoothed') needs a result of "
                             "fuse(run, smooth=True), or compare='paper'")
        methods = [(f"forward ({name})", est, "", "tab:blue"),
                   (f"RTS-smoothed ({name})", est, "smoothed_", "tab:orange")]
    else:
        pre = fuse(precorrect(run)[0], config="paper").estimates
        methods = [(f"forward ({name})", est, "", "tab:blue"),
                   ("paper's filter, pre-corrected", pre, "", "tab:red")]
    if ax is None:
        fig, (ax_p, ax_v) = _figure(1, 2, figsize=(10.0, 4.0))
    else:
        fig, (ax_p, ax_v) = _axes(ax, 2)
    if run.reference_t_ns is not None:
        _clipped_hist(ax_p, [(m, _errors(run, e, p + "position_m") * 1e6, c)
                             for m, e, p, c in methods], bins, bulk, "µm")
    ax_p.set_xlabel("position error against the laser (µm)")
    ax_p.set_ylabel("estimates")
    if run.truth_t_ns is not None and run.truth_velocity_mps is not None:
        tt, tv = run.truth_t_ns, run.truth_velocity_mps
        _clipped_hist(ax_v, [(m, reference_errors(e["t_ns"], e[p + "velocity_mps"], tt, tv)
                              * 1e3, c) for m, e, p, c in methods], bins, bulk, "mm/s")
    ax_v.set_xlabel("velocity error against the truth (mm/s)")
    fig.suptitle(f"Error histograms: {methods[0][0]} against {methods[1][0]}")
    return _save(fig, path)


def pose_error(
    result: Mapping[str, Any],
    run: HexapodRun,
    *,
    ax: Union[Axes, Sequence[Axes], None] = None,
    path: Optional[_PathLike] = None,
) -> Figure:
    """A hexapod's tool-point error over time against the true pose (a simulated run), else
    the 6-DoF tracker (a recorded run): the position error's norm (µm) and the orientation
    error's norm (µrad), FK of the fused legs against FK of the encoders alone (what
    ``strut demo --hexapod`` plots).

    ``result`` is :func:`strut_kf.fuse_hexapod` of ``run``; its ``tool_error`` and
    ``encoder_only_tool_error`` series are the core's (``strut_kf::hexapod::run::
    tool_error_series_against``), its ``tool_error_reference`` names what they were taken
    against (the title says it). ``ax``: one Axes (the position panel only) or two (position,
    orientation).

    Raises:
        ValueError: the run has neither a truth nor a tracker, or ``result`` is not a
            :func:`strut_kf.fuse_hexapod` result.
    """
    keys = ("tool_error", "encoder_only_tool_error", "tool_error_reference")
    if any(k not in result for k in keys):
        raise ValueError("pose_error takes the dict of strut_kf.fuse_hexapod(run, config)")
    fused, enc = result["tool_error"], result["encoder_only_tool_error"]
    reference = result["tool_error_reference"]
    if fused is None or enc is None or reference is None:
        raise ValueError("pose_error needs a reference pose: this run has neither a truth "
                         "nor a tracker")
    legs = run.legs
    t0 = int(legs[0].encoder_t_ns[0]) if legs[0].encoder_t_ns.size else 0
    fig, axes = _axes(ax, 2, sharex=True, figsize=(8.0, 6.0))
    series = [("FK of the encoders alone", enc, _STYLES[1]), ("FK of the fused legs", fused,
                                                               _STYLES[0])]
    for name, s, style in series:
        t = _t_s(s["t_ns"], t0)
        pos_um = np.linalg.norm(np.asarray(s["position_m"]), axis=1) * 1e6
        axes[0].plot(t, pos_um, label=name, **style)
        if len(axes) > 1:
            rot_urad = np.linalg.norm(np.asarray(s["rotation_rad"]), axis=1) * 1e6
            axes[1].plot(t, rot_urad, label=name, **style)
    name = run.geometry.get("name", "hexapod")
    axes[0].set_ylabel("tool-point position error (µm)")
    against = "the true pose" if reference == "truth" else "the 6-DoF tracker"
    axes[0].set_title(f"{name}: tool-point error against {against}")
    axes[0].legend(loc="best", fontsize="small")
    if len(axes) > 1:
        axes[1].set_ylabel("orientation error (µrad)")
        axes[1].set_xlabel("time (s)")
        axes[1].legend(loc="best", fontsize="small")
    else:
        axes[0].set_xlabel("time (s)")
    return _save(fig, path)
