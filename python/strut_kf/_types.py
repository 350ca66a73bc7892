"""The typed dicts of strut_kf's results and configurations (``typing.TypedDict``): what
:class:`strut_kf.FuseResult`, :func:`strut_kf.fuse_file`, :func:`strut_kf.tune` and
:func:`strut_kf.load_config` return, key by key, for type checkers and IDEs. At run time they
are plain dicts."""

from __future__ import annotations

from typing import Literal, Optional, TypedDict

import numpy as np
from numpy.typing import NDArray
import sys

if sys.version_info >= (3, 11):
    from typing import NotRequired
else:  # a dependency of the package on Python < 3.11
    from typing_extensions import NotRequired

_F64 = NDArray[np.float64]

__all__ = ["CalibrateReport", "CalibrateResult", "CalibrationDict", "ConfigDict", "CountersDict",
           "EstimatesDict", "FuseReport", "FuseResultDict", "NoiseTermDict", "ProcessNoiseDict"]


class ProcessNoiseDict(TypedDict):
    """``process_noise`` of a configuration: ``{"model": "paper", "q0_m2ps4"}`` (m²/s⁴ per
    step) or ``{"model": "physical", "accel_white_psd_m2ps3", "bias_rw_psd_m2ps5"}``."""

    model: Literal["paper", "physical"]
    q0_m2ps4: NotRequired[float]
    accel_white_psd_m2ps3: NotRequired[float]
    bias_rw_psd_m2ps5: NotRequired[float]


class CalibrationDict(TypedDict):
    """``calibration`` of a configuration written by :func:`tune` / ``strut tune``."""

    method: Literal["reference", "likelihood"]
    source: NotRequired[str]
    accel_rate_hz: NotRequired[float]
    encoder_rate_hz: NotRequired[float]
    position_std_m: NotRequired[float]
    coverage_2sigma: NotRequired[float]
    mean_nis: NotRequired[float]
    evaluations: int
    converged: bool


class ConfigDict(TypedDict, total=False):
    """A fusion configuration: the configuration file's keys and units (docs/cli.md, format
    version 5). As an argument, missing keys take the paper's values; an unknown key raises
    InvalidParameterError naming it."""

    format: str
    version: int
    process_noise: ProcessNoiseDict
    r_encoder_m2: float
    p0_diag: list[float]
    gate_chi2: Optional[float]
    dropout_after_s: float
    max_latency_s: float
    compliance_s2: float
    compliance_tau_s: float
    max_gap_s: float
    reacquire_after: int
    jerk_psd_m2ps5: float
    backlash_m: float
    model_error_m: float
    shared_model_error_m: float
    accel_full_scale_mps2: float
    accel_offset_mps2: float
    encoder_latency_s: float
    calibration: CalibrationDict
    notes: list[str]


class CountersDict(TypedDict):
    """What the filter saw (:data:`COUNTER_NAMES`)."""

    accel_samples: int
    accel_invalid: int
    fixes: int
    gated: int
    encoder_invalid: int
    out_of_order: int
    reinitialised: int


class FuseReport(TypedDict):
    """The report of a fuse, as ``strut fuse --json`` prints it (accuracy in mm and mm/s)."""

    strut: str
    config: str
    tuning: Optional[dict[str, object]]
    encoder_latency_s: float
    config_values: ConfigDict
    accel_offset_mps2: float
    smooth: bool
    warnings: list[str]
    samples: dict[str, int]
    counters: CountersDict
    nis_mean: Optional[float]
    log_likelihood: Optional[float]
    accuracy: dict[str, Optional[dict[str, float]]]
    truncated: Optional[str]
    messages_written: NotRequired[int]
    error: NotRequired[Optional[str]]


class EstimatesDict(TypedDict):
    """:attr:`FuseResult.estimates`: one column per estimate (one per accelerometer sample)."""

    t_ns: NDArray[np.int64]
    position_m: _F64
    velocity_mps: _F64
    accel_bias_mps2: _F64
    sigma_position_m: _F64
    sigma_velocity_mps: _F64
    sigma_accel_bias_mps2: _F64
    flags: NDArray[np.uint16]
    innovation_m: _F64
    innovation_var_m2: _F64
    nis: _F64
    smoothed_position_m: NotRequired[_F64]
    smoothed_velocity_mps: NotRequired[_F64]
    smoothed_accel_bias_mps2: NotRequired[_F64]
    smoothed_sigma_position_m: NotRequired[_F64]
    smoothed_sigma_velocity_mps: NotRequired[_F64]
    smoothed_sigma_accel_bias_mps2: NotRequired[_F64]


class FuseResultDict(EstimatesDict):
    """:meth:`FuseResult.to_dict` (what :func:`fuse` returned before it returned a
    :class:`FuseResult`): the estimate columns, the filter's scalars, the configuration it ran
    with and the report of ``strut fuse --json``."""

    log_likelihood: float
    mean_nis: float
    counters: CountersDict
    config: ConfigDict
    report: FuseReport


class NoiseTermDict(TypedDict):
    """One Allan noise term: its value in ``unit``, the τ it was read at (s) and its 68 % and
    95 % confidence intervals."""

    value: float
    unit: str
    tau_s: float
    ci68: list[float]
    ci95: list[float]


class CalibrateTermsDict(TypedDict):
    """The noise terms ``strut calibrate`` reports (``None``: no region of that slope)."""

    velocity_random_walk: Optional[NoiseTermDict]
    bias_instability: Optional[NoiseTermDict]
    rate_random_walk: Optional[NoiseTermDict]


class CalibrateReport(TypedDict):
    """The report of ``strut calibrate --json`` (docs/cli.md)."""

    input: str
    strut: str
    rest_segments: int
    rest_samples: int
    accel_offset_mps2: float
    accel_offset_std_unc_mps2: float
    accel_white_psd_m2ps3: Optional[float]
    bias_rw_psd_m2ps5: Optional[float]
    encoder_step_m: Optional[float]
    r_encoder_m2: float
    terms: CalibrateTermsDict
    config_file: Optional[str]
    truncated: Optional[str]


class CalibrateResult(TypedDict):
    """What :func:`calibrate` returns: the configuration file and the report."""

    config: ConfigDict
    report: CalibrateReport
