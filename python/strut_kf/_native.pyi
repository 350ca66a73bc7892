"""Type stubs and documentation of the native extension ``strut_kf._native``.

Every function is implemented in Rust (crate ``strut-py``) as a thin call into the
``strut-kf`` core. Conventions shared by all functions:

- Array arguments accept anything NumPy converts to a real array: float64 arrays are read
  directly; bool, integer and float32 arrays or (nested) lists are converted to float64.
  Complex, object or string data raise ``TypeError``.
- A wrong shape raises :class:`ShapeError` (a ``ValueError``) whose message names the expected
  shape, e.g. ``F must have shape (3, 3), got (2, 2)``.
- Errors of the core raise a subclass of :class:`StrutError` (itself a ``ValueError``).
- Timestamps are integer nanoseconds (int64/uint64 arrays in, int64 arrays out); float arrays
  raise ``TypeError``. Timestamps whose median interval is below 1 µs are refused with
  ``InvalidParameterError`` naming the unit they look like (``strut_kf::strut::run::Run::
  check_time_unit``, the check ``strut fuse`` makes too).
- A NaN or infinite sample in recorded data is a missing sample, never an exception: it is
  counted, flagged and skipped (the core's one NaN policy, ``strut_kf::strut::fusion``).
- Batch functions copy their inputs, release the GIL while they run, and return new arrays
  (``batch_filter``/``batch_filter_ll`` read a C-contiguous float64 ``zs`` in place and can
  write into preallocated arrays given as ``out=``).
"""

import os
from typing import Any, Callable, Iterator, Optional, Sequence, Union, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray
from typing_extensions import final

# pandas is optional (and ships no type information): its DataFrames are typed as Any.
_DataFrame = Any

from strut_kf._types import (
    CalibrateResult,
    ConfigDict,
    CountersDict,
    EstimatesDict,
    FuseReport,
    FuseResultDict,
)

__all__ = [
    "reference_errors",
    "rest_segments",
    "COUNTER_NAMES",
    "FLAG_INVALID_INPUT",
    "FLAG_REINITIALISED",
    "fuse_file",
    "fleet_fuse",
    "fleet_plan",
    "fleet_summary",
    "load_config",
    "save_config",
    "tune",
    "calibrate",
    "twin_best",
    "HexapodRun",
    "calibrate_hexapod",
    "fuse_hexapod",
    "read_hexapod_run",
    "AccelErrorModel",
    "Adc",
    "ArchitecturallySingularError",
    "Encoder",
    "Estimate",
    "FLAG_ACCEL_INVALID",
    "FLAG_DROPOUT",
    "FLAG_ENCODER_INVALID",
    "FLAG_FIX",
    "FLAG_GATED",
    "FLAG_NAMES",
    "FLAG_OUT_OF_ORDER",
    "FLAG_UNINITIALISED",
    "FixOutcome",
    "FuseResult",
    "GatedError",
    "Hexapod",
    "Innovation",
    "InvalidParameterError",
    "InvalidTimeStepError",
    "KalmanFilter",
    "LengthMismatchError",
    "MAX_MEASUREMENTS",
    "MAX_STATES",
    "NoConvergenceError",
    "NonFiniteError",
    "NonMonotonicTimeError",
    "NotFoundError",
    "NotPositiveDefiniteError",
    "NotSymmetricError",
    "PaperTable",
    "Run",
    "RunFileError",
    "ShapeError",
    "SingularJacobianError",
    "StrutError",
    "StrutFusion",
    "TooShortError",
    "__version__",
    "allan_analysis",
    "allan_deviation",
    "batch_filter",
    "batch_filter_ll",
    "batch_filter_many",
    "constant_acceleration",
    "constant_acceleration_discrete",
    "constant_velocity",
    "constant_velocity_discrete",
    "delta_a_p_from_static",
    "detect_static",
    "double_integrate",
    "evaluate",
    "fit_against_encoder",
    "fit_tumble",
    "fuse",
    "inertial_only",
    "output_pool_info",
    "paper_f",
    "paper_q",
    "paper_q_printed",
    "paper_table",
    "precorrect",
    "presets",
    "q_sweep",
    "random_walk_sigma",
    "read_run",
    "release_output_pool",
    "rts_smooth",
    "set_output_pool",
    "simulate",
    "static_mean",
    "steady_state_gain",
    "write_run",
]

__version__: str
MAX_STATES: int
MAX_MEASUREMENTS: int
FLAG_FIX: int
FLAG_GATED: int
FLAG_DROPOUT: int
FLAG_ACCEL_INVALID: int
FLAG_ENCODER_INVALID: int
FLAG_OUT_OF_ORDER: int
FLAG_UNINITIALISED: int
FLAG_REINITIALISED: int
FLAG_INVALID_INPUT: int
FLAG_NAMES: list[str]
"""The name of each flag bit, in bit order (the core's ``flags::NAMES``, as files write them);
``FLAG_<NAME>`` is ``1 << i`` for ``FLAG_NAMES[i]``. ``FLAG_ACCEL_INVALID`` is
``FLAG_INVALID_INPUT`` under the core's older name."""
COUNTER_NAMES: list[str]
"""The names of the filter's counters (the core's ``FusionCounters::NAMES``): the keys of every
``counters`` dict."""






_F64 = NDArray[np.float64]

class StrutError(ValueError):
    """Base class of every error raised by strut_kf (a ``ValueError``)."""

class NonFiniteError(StrutError):
    """An input held NaN or infinity where a finite value is required."""

class NotPositiveDefiniteError(StrutError):
    """A matrix that must be (semi-)definite was not (Cholesky failed)."""

class NotSymmetricError(StrutError):
    """A matrix that must be symmetric was not."""

class InvalidTimeStepError(StrutError):
    """A time step was zero, negative or not finite."""

class NonMonotonicTimeError(StrutError):
    """Timestamps went backwards."""

class InvalidParameterError(StrutError):
    """A parameter was outside its valid range (also: unsupported sizes such as N = 10)."""

class GatedError(StrutError):
    """A measurement was rejected by the innovation gate; the state is unchanged.

    The instance carries the rejected measurement's NIS as attribute ``nis``.
    """

class NoConvergenceError(StrutError):
    """An iteration did not converge.

    Raised by :meth:`Hexapod.forward` (``strict=True``), the instance carries the iterations
    spent as ``iterations`` and the largest leg residual (m) as ``residual_m``.
    """

class LengthMismatchError(StrutError):
    """Inputs had inconsistent lengths."""

class TooShortError(StrutError):
    """A series was too short for the operation."""

class NotFoundError(StrutError):
    """Nothing to work with was found (e.g. no valid encoder fix in a run)."""

class RunFileError(StrutError):
    """A run file could not be read or written (missing, not MCAP, truncated, bad message);
    the message names the file and where."""

class ShapeError(StrutError):
    """An array had the wrong shape (the message names the expected one)."""

class SingularJacobianError(StrutError):
    """A kinematic Jacobian was singular: its condition number (largest over smallest
    singular value) is above 1e10, or infinite. The instance carries it as ``condition``."""

class ArchitecturallySingularError(StrutError):
    """A hexapod design is singular at every pose (e.g. similar base and platform hexagons,
    corresponding corners joined). The instance carries the smallest condition number found
    over the probe poses as ``condition``."""

@final
class Hexapod:
    """A six-strut (Gough–Stewart) hexapod: kinematics and pose uncertainty
    (``strut_kf::hexapod``).

    Frames and units: base joints ``b_i`` in the base frame, platform joints ``a_i`` in the
    platform frame, both in m; leg ``i`` joins ``b_i`` to ``a_i``. A pose is the platform
    origin's position (m, base frame) and a unit quaternion ``[x, y, z, w]`` (ROS / Foxglove
    order) that rotates platform vectors into the base frame; its norm must be within 1e-5
    of one. Leg length ``l_i = |t + R a_i - b_i|``.

    Arguments:
        base_joints_m: ``(6, 3)`` base joints, m.
        platform_joints_m: ``(6, 3)`` platform joints, m.

    Raises:
        ShapeError: an argument is not ``(6, 3)``.
        NonFiniteError: a joint holds NaN or infinity.
        InvalidParameterError: two joints of one side coincide, or three base joints are
            collinear (coplanar joints are fine).
        ArchitecturallySingularError: the design is singular at every probe pose.
    """

    def __new__(cls, base_joints_m: ArrayLike, platform_joints_m: ArrayLike) -> "Hexapod": ...
    @staticmethod
    def preset(name: str) -> Hexapod:
        """A published or reference design by name (see :meth:`preset_names`):
        ``"gough_stewart_6_6"`` (project-defined 6-6 machine-tool layout), ``"rubin_camera"``
        and ``"rubin_m2"`` (Rubin Observatory hexapods, lsst-ts/ts_mthexapod constants).

        Raises:
            InvalidParameterError: unknown name (the message lists the known ones).
        """
    @staticmethod
    def preset_names() -> list[str]:
        """Names accepted by :meth:`preset`."""
    @property
    def base_joints_m(self) -> _F64:
        """Base joints, ``(6, 3)``, m, base frame."""
    @property
    def platform_joints_m(self) -> _F64:
        """Platform joints, ``(6, 3)``, m, platform frame."""
    @property
    def name(self) -> Optional[str]:
        """Preset name, or ``None`` for a hexapod built from joints."""
    @property
    def source(self) -> Optional[str]:
        """Where the preset's numbers come from, or ``None``."""
    @property
    def home(self) -> Optional[tuple[_F64, _F64]]:
        """The preset's home pose ``(position (3,), quat (4,))``, or ``None``."""
    @property
    def leg_range_m(self) -> Optional[_F64]:
        """The preset's allowed length of each leg, ``(6, 2)`` as ``[min, max]`` in m (home
        length plus the strut stroke), or ``None``."""
    def leg_lengths(self, positions: ArrayLike, quats: ArrayLike) -> _F64:
        """Inverse kinematics of ``n`` poses.

        Arguments:
            positions: ``(n, 3)`` platform-origin positions, m, base frame.
            quats: ``(n, 4)`` orientations ``[x, y, z, w]``.

        Returns:
            ``(n, 6)`` leg lengths, m.

        Raises:
            ShapeError: wrong shapes. NonFiniteError / InvalidParameterError: a row holds NaN,
            a non-unit quaternion or puts a platform joint on its base joint (the message
            starts with ``row k:``).
        """
    def length_rates(
        self, position: ArrayLike, quat: ArrayLike, velocity: ArrayLike, angular_velocity: ArrayLike
    ) -> _F64:
        """Leg length rates ``(6,)``, m/s, at one pose under a twist: ``velocity`` (3,) of the
        platform origin, m/s, and ``angular_velocity`` (3,), rad/s, both in the base frame
        (``l̇_i = u_i · (v + ω × R a_i)``)."""
    def forward(
        self,
        lengths: ArrayLike,
        guess_position: ArrayLike,
        guess_quat: ArrayLike,
        *,
        strict: bool = False,
        tolerance_m: Optional[float] = None,
        max_iterations: Optional[int] = None,
    ) -> tuple[_F64, _F64, NDArray[np.int64]]:
        """Forward kinematics of ``n`` rows of leg lengths: damped Newton with the rotation
        updated on SO(3). Row 0 starts from the guess, every later row from the solution of
        the last row that succeeded.

        Arguments:
            lengths: ``(n, 6)`` leg lengths, m.
            guess_position: ``(3,)`` starting position, m.
            guess_quat: ``(4,)`` starting orientation ``[x, y, z, w]``.
            strict: raise at the first failed row instead of filling it with NaN.
            tolerance_m: largest leg residual accepted, m (default 1e-12).
            max_iterations: iteration limit per row (default 50).

        Returns:
            ``(positions (n, 3), quats (n, 4), iterations (n,))``; a failed row holds NaN and
            iteration count -1.

        Raises:
            ShapeError: wrong shapes. With ``strict=True``: ``NoConvergenceError``,
            ``SingularJacobianError``, ``NonFiniteError``, ``InvalidParameterError`` whose
            message starts with ``row k:``.
        """
    def jacobian(self, position: ArrayLike, quat: ArrayLike) -> _F64:
        """The ``(6, 6)`` Jacobian of the leg lengths w.r.t. ``[position (m), small rotation
        (rad)]``, both in the base frame; row ``i`` is ``[u_i, (R a_i) × u_i]``."""
    def condition_number(self, position: ArrayLike, quat: ArrayLike) -> float:
        """Condition number of the Jacobian at a pose (largest over smallest singular value;
        ``inf`` when singular)."""
    def pose_covariance(self, position: ArrayLike, quat: ArrayLike, leg_cov: ArrayLike) -> _F64:
        """Pose covariance ``J⁻¹ Σ_L J⁻ᵀ`` ``(6, 6)`` at a pose.

        Arguments:
            position: ``(3,)`` m. quat: ``(4,)`` ``[x, y, z, w]``.
            leg_cov: legs' covariance, m²: ``(6,)`` variances of independent legs or a full
                symmetric ``(6, 6)`` matrix.

        Returns:
            ``(6, 6)`` ordered ``[x, y, z, θx, θy, θz]``: position in m, rotation vector in
            rad, both in the base frame.

        Raises:
            ShapeError, NonFiniteError, NotSymmetricError, NotPositiveDefiniteError (a negative
            variance), SingularJacobianError.
        """

@final
class Innovation:
    """The innovation of one update (all values of the prior, before the update)."""

    @property
    def y(self) -> _F64:
        """Innovation ``z − H x⁻``, shape ``(M,)``; zero where ``z`` was missing."""
    @property
    def S(self) -> _F64:
        """Innovation covariance ``H P⁻ Hᵀ + R``, shape ``(M, M)``; unit diagonal where missing."""
    @property
    def nis(self) -> float:
        """Normalised innovation squared ``yᵀ S⁻¹ y`` (χ², one dof per present dimension)."""
    @property
    def log_likelihood(self) -> float:
        """``ln N(y; 0, S)`` of the prior innovation (0 when the update was skipped)."""

@final
class KalmanFilter:
    """Linear Kalman filter with N = 1…9 states and M = 1…6 measurement dimensions.

    Backed by the core's const-generic ``KalmanFilter<f64, N, M>``: Joseph-form update with a
    Cholesky solve, exactly symmetric ``P``, optional χ² gate. ``N`` comes from ``x0``. ``M``
    is fixed by ``dim_z`` or else by the length of ``z`` at the first :meth:`update`; after
    that a ``z`` of another length raises :class:`ShapeError`.

    Arguments:
        x0: initial state, shape ``(N,)`` or ``(N, 1)``.
        P0: initial covariance, shape ``(N, N)``; finite, symmetric, positive semi-definite.
        dim_z: measurement dimension M (1…6), or ``None`` to take it from the first update.

    Raises:
        InvalidParameterError: N or ``dim_z`` out of range.
        ShapeError: ``P0`` not ``(N, N)``.
        NonFiniteError, NotSymmetricError, NotPositiveDefiniteError: bad ``x0``/``P0``.
    """

    def __new__(cls, x0: ArrayLike, P0: ArrayLike, dim_z: Optional[int] = None) -> "KalmanFilter": ...
    @property
    def dim_x(self) -> int:
        """Number of states N."""
    @property
    def dim_z(self) -> Optional[int]:
        """Measurement dimension M, or ``None`` until fixed."""
    @property
    def x(self) -> _F64:
        """State estimate, shape ``(N,)`` (a copy)."""
    @property
    def P(self) -> _F64:
        """State covariance, shape ``(N, N)`` (a copy, exactly symmetric)."""
    @property
    def K(self) -> _F64:
        """Gain of the last update, shape ``(N, M)`` (zero before the first)."""
    @property
    def gate(self) -> Optional[float]:
        """χ² gate threshold on the NIS, or ``None``. Settable (see :meth:`set_gate`)."""
    @gate.setter
    def gate(self, threshold: Optional[float]) -> None: ...
    def set_gate(self, threshold: Optional[float]) -> None:
        """Sets (or with ``None`` removes) the innovation gate.

        Arguments:
            threshold: χ² threshold (finite, > 0), e.g. 6.63 for 1 % false rejections at M = 1.

        Raises:
            InvalidParameterError: threshold not finite and > 0.
        """
    def set_state(self, x: ArrayLike, P: ArrayLike) -> None:
        """Replaces the estimate and its covariance (checked as in the constructor).

        Raises:
            ShapeError, NonFiniteError, NotSymmetricError, NotPositiveDefiniteError.
        """
    def predict(
        self,
        F: ArrayLike,
        Q: ArrayLike,
        B: Optional[ArrayLike] = None,
        u: Optional[ArrayLike] = None,
    ) -> None:
        """Time update ``x ← F x (+ B u)``, ``P ← F P Fᵀ + Q``.

        Arguments:
            F: transition, ``(N, N)``, finite.
            Q: process noise, ``(N, N)``, symmetric positive semi-definite.
            B: control matrix ``(N, U)`` (U = 1…9), together with ``u``.
            u: control input ``(U,)``.

        Raises:
            ShapeError: wrong shapes. NonFiniteError, NotSymmetricError,
            NotPositiveDefiniteError: bad ``F``/``Q``/``B``/``u`` (the filter is unchanged).
            InvalidParameterError: only one of ``B`` and ``u`` given.
        """
    def update(self, z: ArrayLike, H: ArrayLike, R: ArrayLike) -> Innovation:
        """Measurement update ``z = H x + v``, ``v ~ N(0, R)``, in Joseph form.

        NaN entries of ``z`` are missing (exact masked update: their rows of ``H`` and
        rows/columns of ``R`` are ignored, NaN allowed there); an all-NaN ``z`` leaves the
        filter unchanged and returns a zero innovation. ``±inf`` is an error.

        Arguments:
            z: measurement ``(M,)`` (or ``(M, 1)``; a scalar for M = 1).
            H: measurement matrix ``(M, N)``.
            R: measurement noise ``(M, M)``, symmetric positive definite.

        Returns:
            The prior :class:`Innovation`.

        Raises:
            ShapeError: wrong shapes, or ``z`` of another length than the fixed M.
            GatedError: NIS above the gate (filter unchanged).
            NonFiniteError, NotSymmetricError, NotPositiveDefiniteError: bad inputs.
        """
    def set_model(self, F: ArrayLike, Q: ArrayLike, H: ArrayLike, R: ArrayLike) -> None:
        """Stores the model of :meth:`step`: ``F``, ``Q`` of :meth:`predict` and ``H``, ``R`` of
        :meth:`update`, checked once here as those two check them (the filter is unchanged).
        ``H`` fixes M.

        Arguments:
            F: transition, ``(N, N)``, finite.
            Q: process noise, ``(N, N)``, symmetric positive semi-definite.
            H: measurement matrix ``(M, N)`` (or ``(N,)`` for M = 1), finite.
            R: measurement noise ``(M, M)``, symmetric positive definite.

        Raises:
            ShapeError: wrong shapes, or ``H`` of another M than the fixed one.
            NonFiniteError, NotSymmetricError, NotPositiveDefiniteError: a bad matrix.
        """
    def step(self, z: ArrayLike) -> Innovation:
        """One filter step with the model of :meth:`set_model`: ``predict(F, Q)`` then
        ``update(z, H, R)``, the same numbers as those two calls, in one call.

        ``z`` is read as :meth:`update` reads it: NaN entries are missing, an all-NaN ``z``
        only predicts (and returns a zero innovation), ``±inf`` is an error. A ``z`` of the
        wrong length or type is refused before anything changes; an error of the update
        (``NonFiniteError``, ``GatedError``) leaves the prediction applied, as after
        ``predict`` then a failed ``update``.

        Arguments:
            z: measurement ``(M,)`` (or ``(M, 1)``; a scalar for M = 1).

        Returns:
            The prior :class:`Innovation` of the update.

        Raises:
            InvalidParameterError: no model set. ShapeError: ``z`` not of length M.
            TypeError: ``z`` not numeric. GatedError: NIS above the gate.
            NonFiniteError: ``z`` holds ``±inf``.
        """

def batch_filter(
    x0: ArrayLike,
    P0: ArrayLike,
    F: ArrayLike,
    Q: ArrayLike,
    H: ArrayLike,
    R: ArrayLike,
    zs: ArrayLike,
    *,
    out: Optional[tuple[_F64, _F64]] = None,
) -> tuple[_F64, _F64]:
    """Runs a Kalman filter over all measurements, as filterpy's ``KalmanFilter.batch_filter``.

    Each step predicts with ``F``, ``Q`` and then updates with the row ``zs[k]``; NaN entries
    are missing (masked update) and an all-NaN row is no measurement (filterpy's ``None``).
    Runs in Rust with the GIL released, writing straight into the output arrays.

    Arguments:
        x0: initial state ``(N,)``, N = 1…9.
        P0: initial covariance ``(N, N)``.
        F: transition ``(N, N)``.
        Q: process noise ``(N, N)``.
        H: measurement matrix ``(M, N)`` (M = 1…6; ``(N,)`` for M = 1).
        R: measurement noise ``(M, M)``.
        zs: measurements ``(T, M)`` (``(T,)`` for M = 1).
        out: optional preallocated outputs ``(xs, Ps)``: C-contiguous, writeable float64
            arrays of shapes ``(T, N)`` and ``(T, N, N)``, sharing no memory with ``zs``.
            They are filled and returned (no new arrays: for repeated runs of one length,
            this saves allocating and first-touching ~100 bytes a step). On an error the
            rows before the failing step are written.

    Returns:
        ``(xs, Ps)``: posterior means ``(T, N)`` and covariances ``(T, N, N)`` (the arrays
        of ``out`` when given). Without ``out``, outputs of at least 1 MiB are views of
        buffers of the extension's output pool (``xs.base``; ``owndata`` is False, the
        arrays are writeable, aligned, C-contiguous float64): once every view of a result
        is gone, its buffers serve the next call, so a loop that drops each result runs on
        pages already mapped, as with ``out=``. See :func:`output_pool_info`.

    Raises:
        ShapeError: wrong shapes (``out`` included). InvalidParameterError: sizes out of
        range; ``out`` not C-contiguous, read-only or overlapping another argument.
        TypeError: ``out`` not a tuple of two float64 arrays.
        StrutError subclasses: a core error, its message prefixed with the failing step.
    """

def batch_filter_ll(
    x0: ArrayLike,
    P0: ArrayLike,
    F: ArrayLike,
    Q: ArrayLike,
    H: ArrayLike,
    R: ArrayLike,
    zs: ArrayLike,
    *,
    out: Optional[tuple[_F64, _F64, _F64]] = None,
) -> tuple[_F64, _F64, _F64]:
    """:func:`batch_filter` that also returns each step's log-likelihood.

    ``out``, when given, is ``(xs, Ps, log_likelihood)`` (the last ``(T,)``), as for
    :func:`batch_filter`.

    Returns:
        ``(xs, Ps, log_likelihood)``, the last of shape ``(T,)``: ``ln N(y; 0, S)`` of each
        step's prior innovation (over the present dimensions), 0 for a step without one.

    Raises:
        As :func:`batch_filter`.
    """

def batch_filter_many(
    x0: ArrayLike,
    P0: ArrayLike,
    F: ArrayLike,
    Q: ArrayLike,
    H: ArrayLike,
    R: ArrayLike,
    zs: ArrayLike,
    threads: int = 2,
) -> tuple[_F64, _F64]:
    """K independent filters of one model run together by the core's filter bank.

    Each filter has :func:`batch_filter`'s semantics (predict, then update with its column
    of ``zs``); the bank stores them as a structure of arrays, vectorised across filters, and
    splits them over ``threads`` threads with the GIL released (Monte-Carlo runs, the six
    struts of a hexapod).

    Arguments:
        x0: initial means ``(K, N)``, or ``(N,)`` for all.
        P0: initial covariances ``(K, N, N)``, or ``(N, N)`` for all.
        F: transition ``(N, N)``.
        Q: process noise ``(N, N)``.
        H: a unit row ``(1, N)`` or ``(N,)``: the bank measures one state directly.
        R: measurement variance, a scalar for all or ``(K,)``.
        zs: measurements ``(T, K)``; NaN = no measurement for that filter at that step.
        threads: worker threads (>= 1).

    Returns:
        ``(xs, Ps)``: the means ``(T, K, N)`` after every step and the final covariances
        ``(K, N, N)``. ``xs``, when at least 1 MiB, is a view of an output-pool buffer, as
        for :func:`batch_filter`.

    Raises:
        ShapeError: wrong shapes. InvalidParameterError: H not a unit row, threads < 1, N
        outside 1..9. NonFiniteError, NotPositiveDefiniteError, NotSymmetricError: bad inputs.
    """

def output_pool_info() -> dict[str, Union[bool, int]]:
    """The state of the output pool of :func:`batch_filter`, :func:`batch_filter_ll` and
    :func:`batch_filter_many`.

    Fresh outputs of at least ``min_bytes`` (1 MiB) are views of buffers the pool keeps:
    when every view of a result (slices, ``.base``, memoryviews included) is gone, the
    buffer is idle and the next output of ``len`` to ``2 len`` entries is written into it
    instead of into new memory. Pages of new large arrays are zeroed by the kernel on first
    touch (≈ 10 ns a sample of ``batch_filter``'s ~100 bytes of outputs); reused ones are
    not. A buffer still used by a live array is never handed out, from any thread. The pool
    keeps at most ``max_buffers`` (8) buffers and ``max_bytes`` in all (512 MiB by default,
    buffers in use included; idle ones are evicted, least recently used first, to make room,
    and outputs that do not fit are not pooled). Set the bound with :func:`set_output_pool`
    or, at import, the environment variable ``STRUT_KF_OUTPUT_POOL_MB`` (MiB; 0 = off).

    Returns:
        ``enabled``, ``max_bytes``, ``max_buffers``, ``min_bytes``, ``buffers`` and
        ``bytes`` (kept, in use or idle), ``idle_buffers``, ``idle_bytes``, and since import
        or the last :func:`set_output_pool`: ``reuses`` (outputs written into an idle
        buffer) and ``allocations`` (buffers allocated and kept).
    """

def release_output_pool() -> int:
    """Forgets every buffer of the output pool.

    Idle buffers are freed now; buffers still used by results are freed with their last
    view, as any NumPy array. The pool stays on and fills again with later calls.

    Returns:
        The bytes of the idle buffers freed.
    """

def set_output_pool(max_bytes: int) -> None:
    """Sets the bound of the output pool in bytes (0 turns it off), releases its buffers
    (:func:`release_output_pool`) and zeroes its counters.

    Raises:
        OverflowError: ``max_bytes`` negative.
    """

def rts_smooth(xs: ArrayLike, Ps: ArrayLike, Fs: ArrayLike, Qs: ArrayLike) -> tuple[_F64, _F64]:
    """Rauch–Tung–Striebel smoothing of filtered estimates, as filterpy's ``rts_smoother``.

    The priors ``F x_k``, ``F P_k Fᵀ + Q`` are recomputed from the posteriors by the core's
    predict step; the backward pass is ``strut_kf::filter::smoother::rts_smooth`` (Cholesky solve,
    no inverse).

    Arguments:
        xs: filtered means ``(T, N)``.
        Ps: filtered covariances ``(T, N, N)``.
        Fs: transition ``(N, N)`` for every step, or ``(T, N, N)`` with ``Fs[k]`` the
            transition from step ``k`` to ``k + 1`` (filterpy 2.0's indexing; the last one is
            unused).
        Qs: process noise, ``(N, N)`` or ``(T, N, N)``, indexed as ``Fs``.

    Returns:
        ``(xs_smooth, Ps_smooth)`` of the shapes of ``xs``, ``Ps``.

    Raises:
        ShapeError: wrong shapes. NotPositiveDefiniteError: a prior covariance is singular.
        NonFiniteError, NotSymmetricError: bad inputs.
    """

def steady_state_gain(
    F: ArrayLike,
    Q: ArrayLike,
    H: ArrayLike,
    R: ArrayLike,
    max_iter: int = 100000,
    tol: Optional[float] = None,
) -> tuple[_F64, _F64]:
    """Steady-state Kalman gain by the core's DARE solver (doubling + Riccati recursion).

    Arguments:
        F, Q: ``(N, N)`` transition and process noise.
        H, R: ``(M, N)`` measurement matrix and ``(M, M)`` noise.
        max_iter: recursion-step limit.
        tol: relative convergence tolerance (default 100 ε).

    Returns:
        ``(K, P)``: gain ``(N, M)`` and steady-state prior covariance ``(N, N)``.

    Raises:
        NoConvergenceError: the model is not detectable/stabilisable enough.
        ShapeError, NonFiniteError, NotSymmetricError, NotPositiveDefiniteError,
        InvalidParameterError.
    """

def constant_velocity(dt: float, q: float) -> tuple[_F64, _F64]:
    """Constant-velocity model ``[p, v]``, continuous white acceleration of PSD ``q`` (m²/s³).

    Returns:
        ``(F, Q)``, each ``(2, 2)``; ``Q = q [[T³/3, T²/2], [T²/2, T]]``.

    Raises:
        InvalidTimeStepError: ``dt`` not finite and > 0.
        InvalidParameterError: ``q`` negative or not finite.
    """

def constant_velocity_discrete(dt: float, sigma: float) -> tuple[_F64, _F64]:
    """Constant-velocity model, piecewise-constant acceleration of σ ``sigma`` (m/s²).

    Returns:
        ``(F, Q)``, ``Q = σ² [[T⁴/4, T³/2], [T³/2, T²]]``.

    Raises:
        InvalidTimeStepError, InvalidParameterError.
    """

def constant_acceleration(dt: float, q: float) -> tuple[_F64, _F64]:
    """Constant-acceleration model ``[p, v, a]``, continuous white jerk of PSD ``q`` (m²/s⁵).

    Returns:
        ``(F, Q)``, each ``(3, 3)``; exact Van Loan ``Q``.

    Raises:
        InvalidTimeStepError, InvalidParameterError.
    """

def constant_acceleration_discrete(dt: float, sigma: float) -> tuple[_F64, _F64]:
    """Constant-acceleration model, piecewise-constant jerk (filterpy's
    ``Q_discrete_white_noise(dim=3, dt, var=sigma**2)``).

    Returns:
        ``(F, Q)``, each ``(3, 3)``.

    Raises:
        InvalidTimeStepError, InvalidParameterError.
    """

def paper_f(dt: float) -> _F64:
    """The paper's transition matrix, eq. (7), ``(3, 3)``.

    Raises:
        InvalidTimeStepError.
    """

def paper_q(dt_s: float, q0_m2ps4: float) -> _F64:
    """The paper's process noise, eq. (8) corrected (symmetric), ``(3, 3)``.

    Arguments:
        dt_s: filter step, s.
        q0_m2ps4: the paper's ``Q(0)``, variance of the acceleration-error increment a step,
            m²/s⁴.

    Raises:
        InvalidTimeStepError, InvalidParameterError.
    """

def paper_q_printed(dt_s: float, q0_m2ps4: float) -> _F64:
    """Eq. (8) exactly as printed (asymmetric: not a covariance; ``predict`` refuses it).

    Raises:
        InvalidTimeStepError, InvalidParameterError.
    """

def allan_deviation(
    samples: ArrayLike, rate_hz: float, taus: Optional[ArrayLike] = None
) -> tuple[_F64, _F64]:
    """Overlapping Allan deviation, as allantools ``oadev(samples, rate_hz, data_type="freq",
    taus=taus)``.

    Arguments:
        samples: frequency-type series (e.g. acceleration, m/s²), ``(n,)``, finite.
        rate_hz: sample rate, Hz.
        taus: averaging times, s (rounded to whole samples; invalid ones dropped), or
            ``None`` for octaves.

    Returns:
        ``(taus, adev)``, each ``(k,)``, in increasing τ.

    Raises:
        NonFiniteError: NaN/inf samples. TooShortError: fewer than 3 samples.
        InvalidParameterError: bad rate or taus.
    """

def allan_analysis(
    samples: ArrayLike,
    rate_hz: float,
    taus: Optional[ArrayLike] = None,
    *,
    min_clusters: int = 10,
) -> dict[str, object]:
    """Allan points and the IEEE Std 952 noise terms read off them; a term is read only off
    points with at least ``min_clusters`` independent clusters ``n // m``.

    Returns:
        dict with arrays ``taus``, ``adev``, ``adev_err``, ``m``, ``n``, ``clusters``,
        ``dropped_taus`` (too few clusters: not used for the terms), ``unused_taus``
        (requested τ the record cannot hold) and ``terms``: a dict ``quantisation``,
        ``velocity_random_walk``, ``bias_instability``, ``rate_random_walk``, each ``None``
        or a dict ``value``, ``ci68``, ``ci95``, ``tau_s``, ``unit``.

    Raises:
        As :func:`allan_deviation`.
    """

@final
class Estimate:
    """One fused estimate of the strut (SI units)."""

    @property
    def t_ns(self) -> int: ...
    @property
    def position_m(self) -> float: ...
    @property
    def velocity_mps(self) -> float: ...
    @property
    def accel_bias_mps2(self) -> float: ...
    @property
    def sigma_position_m(self) -> float: ...
    @property
    def sigma_velocity_mps(self) -> float: ...
    @property
    def sigma_accel_bias_mps2(self) -> float: ...
    @property
    def flags(self) -> int:
        """``FLAG_*`` bits."""

@final
class FixOutcome:
    """The outcome of an accepted encoder fix."""

    @property
    def innovation_m(self) -> float: ...
    @property
    def innovation_var_m2(self) -> float: ...
    @property
    def nis(self) -> float: ...
    @property
    def log_likelihood(self) -> float: ...

_ConfigLike = Union[str, "os.PathLike[str]", ConfigDict, dict[str, object], None]

@final
class StrutFusion:
    """The paper's streaming inertial/encoder fusion filter (Sec. IV), closed loop.

    Arguments:
        config: ``"paper"`` / ``None`` for the paper's configuration, a configuration file's
            path (``strut tune -o``, :func:`save_config`), or a :class:`ConfigDict` of the
            file's keys overriding the paper's (e.g. ``{"gate_chi2": 9.0}``). ``"auto"`` needs
            a run: use :func:`tune` or :func:`fuse`.

    Raises:
        InvalidParameterError: unknown key (named), invalid value, ``"auto"``, ``"best"``.
        TypeError: not a str, path or dict. RunFileError: the file cannot be read.
    """

    def __new__(cls, config: _ConfigLike = None) -> "StrutFusion": ...
    @property
    def config(self) -> ConfigDict:
        """The configuration, as a dict of the configuration file's keys."""
    def step_accel(self, t_ns: int, accel_mps2: float) -> Estimate:
        """One accelerometer sample (m/s², NaN = invalid, skipped) at ``t_ns``.

        Raises:
            NonMonotonicTimeError: time went backwards (nothing changed).
        """
    def fix_encoder(self, t_ns: int, position_m: float) -> Optional[FixOutcome]:
        """One encoder fix (m) at ``t_ns`` (earlier than the filter time by at most
        ``max_latency_s``: applied as a delayed fix).

        Returns:
            the outcome, or ``None`` for a NaN/infinite position: skipped, counted in
            ``encoder_invalid`` and flagged, as :meth:`step_accel` skips a NaN sample.

        Raises:
            GatedError: rejected by the gate. NonMonotonicTimeError: older than the latency
            limit.
        """
    def advance_to(self, t_ns: int) -> None:
        """Advances the clock to ``t_ns`` holding the last acceleration.

        Raises:
            NonMonotonicTimeError.
        """
    def estimate(self) -> Estimate:
        """The current estimate."""
    def reset(self) -> None:
        """Back to the uninitialised state (configuration and counters kept)."""
    @property
    def is_initialised(self) -> bool: ...
    @property
    def time_ns(self) -> Optional[int]: ...
    @property
    def state(self) -> _F64:
        """Full state ``[p, v, c, d, a]`` (m, m/s, m/s², m, m/s²; ``c = −accel_bias``, ``d``
        the drive's deflection, ``a`` the end's acceleration in the measurement form, else 0)."""
    @property
    def covariance(self) -> _F64:
        """Full-state covariance ``(5, 5)``."""
    @property
    def counters(self) -> CountersDict:
        """Counts, one key of :data:`COUNTER_NAMES` each."""


@final
class FuseResult:
    """What :func:`fuse` returns: the estimate columns (:attr:`estimates`), the report of
    ``strut fuse --json`` (:attr:`report`) and the filter's scalars, with :meth:`to_pandas`.
    Dict-style access (``result["position_m"]``, ``result["report"]``) is kept for one
    release."""

    @property
    def estimates(self) -> EstimatesDict:
        """One column per estimate (one per accelerometer sample); ``t_ns`` is int64 ns."""
    @property
    def report(self) -> FuseReport:
        """The report of ``strut fuse --json`` on the same run."""
    @property
    def config(self) -> ConfigDict:
        """The configuration the filter ran with (a configuration file's dict)."""
    @property
    def counters(self) -> CountersDict: ...
    @property
    def log_likelihood(self) -> float: ...
    @property
    def mean_nis(self) -> float: ...
    @property
    def start_ns(self) -> Optional[int]:
        """The run's start, ns (the origin of the :meth:`to_pandas` index)."""
    def to_pandas(self, absolute: bool = False) -> _DataFrame:
        """The estimates as a DataFrame: ``timedelta64[ns]`` index since the run's start (or
        ``datetime64[ns]`` with ``absolute``), ``attrs["start_ns"]`` and ``attrs["report"]``.

        Raises:
            ImportError: pandas is not installed (``pip install 'strut_kf[pandas]'``).
        """
    def to_dict(self) -> FuseResultDict:
        """Everything as the one dict :func:`fuse` returned before this class."""
    def keys(self) -> list[str]: ...
    def get(self, key: str, default: object = None) -> Any: ...
    def __getitem__(self, key: str, /) -> Any: ...
    def __contains__(self, key: str, /) -> bool: ...
    def __iter__(self) -> Iterator[str]: ...
    def __len__(self) -> int: ...

def fuse(
    run: Union["Run", ArrayLike, None] = None,
    accel_mps2: Optional[ArrayLike] = None,
    encoder_t_ns: Optional[ArrayLike] = None,
    encoder_pos_m: Optional[ArrayLike] = None,
    *,
    accel_t_ns: Optional[ArrayLike] = None,
    config: _ConfigLike = None,
    accel_valid: Optional[ArrayLike] = None,
    encoder_valid: Optional[ArrayLike] = None,
    encoder_latency_s: Optional[float] = None,
    smooth: bool = False,
    max_gap_ns: Optional[int] = None,
    progress: Union[bool, Callable[[int, int], object], None] = None,
) -> FuseResult:
    """Fuses a whole run in memory, making the decisions of ``strut fuse`` on the same run
    (``strut_io::app``): the same configuration, latency and estimates, bit for bit.

    Called as ``fuse(run)`` with a :class:`Run`, or ``fuse(accel_t_ns, accel_mps2,
    encoder_t_ns, encoder_pos_m)`` with arrays (the first positionally or as ``accel_t_ns=``).

    Arguments:
        progress: ``True`` for a bar over ``auto``'s tuning (tqdm when installed, else a line
            on stderr every second), or a callable ``progress(done, total)`` called after each
            of its filter passes (``total`` is the planned passes; ``done == total`` once at
            the end). Nothing is reported for a configuration that needs no tuning.

    Returns:
        :class:`FuseResult`.

    Raises:
        ShapeError, TypeError, InvalidParameterError (implausible timestamps, unknown
        configuration key), NonMonotonicTimeError, TooShortError, NotFoundError, RunFileError.
    """

def fuse_file(
    input: Union[str, "os.PathLike[str]"],
    output: Union[str, "os.PathLike[str]"],
    *,
    config: _ConfigLike = None,
    strut: Optional[str] = None,
    smooth: bool = False,
    encoder_latency_s: Optional[float] = None,
    estimate_every: int = 1,
    estimate_block: Optional[int] = None,
    accel_block: Optional[int] = None,
    compression: str = "zstd",
    max_gap_ns: Optional[int] = None,
    progress: Union[bool, Callable[[int, int], object], None] = None,
    ros2_map: Optional[_PathLike] = None,
    accel_topic: Optional[str] = None,
    accel_axis: Optional[str] = None,
    encoder_topic: Optional[str] = None,
    joint: Optional[str] = None,
    encoder_index: Optional[int] = None,
    encoder_scale: Optional[float] = None,
    reference_topic: Optional[str] = None,
    reference_joint: Optional[str] = None,
    reference_index: Optional[int] = None,
    reference_scale: Optional[float] = None,
    stamp: Optional[str] = None,
    strict: bool = False,
) -> FuseReport:
    """``strut fuse INPUT -o OUTPUT`` as a function: the same decisions and the same output
    file (streaming with bounded memory; ``smooth`` reads the run into memory).

    Arguments:
        input: the run (MCAP). output: the fused MCAP (never the input).
        config, encoder_latency_s, smooth, max_gap_ns: as :func:`fuse`.
        strut: the strut to fuse (default ``strut``, or the file's only strut).
        estimate_every: write every N-th estimate (streaming).
        estimate_block, accel_block: samples per block message (``None``: blocks above 2 kHz).
        compression: ``"zstd"``, ``"lz4"`` or ``"none"``.
        progress: as :func:`fuse`, over ``auto``'s tuning (the streaming pass that follows,
            over a million samples a second, is not counted).
        ros2_map, accel_topic, accel_axis, encoder_topic, joint, encoder_index, encoder_scale,
            reference_topic, reference_joint, reference_index, reference_scale, stamp, strict:
            read a ROS 2 bag (an ``.mcap`` file or a ``ros2 bag record`` directory) through
            this mapping, as ``strut``'s ``--ros2-map FILE``, ``--accel-topic``,
            ``--accel-axis`` (``"x"``, ``"-y"``, ``"a,b,c"``), ``--encoder-topic``,
            ``--joint``, ``--encoder-index``, ``--encoder-scale`` (m per unit),
            ``--reference-*``, ``--stamp`` (``"header"`` or ``"log_time"``) and ``--strict``
            (a stamp that goes backwards is an error, else it is dropped and counted) do
            (``docs/ros2.md``). Without any of them, ``input`` is a strut run
            file. A bag's stamps that went backwards count in the report's ``out_of_order``.

    Returns:
        the report (:class:`FuseReport`), with ``messages_written`` and ``error`` (why the
        input broke in the middle, else ``None``; a ``UserWarning`` says so too).

    Raises:
        RunFileError: the input cannot be opened or is not MCAP; a bag topic of the wrong
        type, a topic or joint the bag lacks. InvalidParameterError: the output is the
        input, a bad option, ``"best"``, a mapping that is incomplete or wrong.
    """

def fleet_plan(
    inputs: Sequence[Union[str, "os.PathLike[str]"]],
    out_dir: Union[str, "os.PathLike[str]"],
) -> list[dict[str, str]]:
    """The runs of a batch, by the rules of ``strut fuse INPUTS... -o OUT_DIR/`` (the native
    half of :func:`strut_kf.fleet.plan`).

    Arguments:
        inputs: run files, directories (walked for ``*.mcap``) and patterns.
        out_dir: the output directory.

    Returns:
        one dict a run: ``name`` (the input's path relative to the directory or pattern it
        came from, less ``.mcap``), ``input``, ``output`` (``OUT_DIR/<name>.fused.mcap``) and
        ``report`` (``OUT_DIR/<name>.report.json``).

    Raises:
        RunFileError: a missing path, a pattern matching nothing, a directory without a
        ``.mcap`` file, an output directory that is a file. InvalidParameterError: two inputs
        that would write the same output, an output that is an input, no input.
    """

def fleet_fuse(
    name: Union[str, "os.PathLike[str]"],
    input: Union[str, "os.PathLike[str]"],
    output: Union[str, "os.PathLike[str]"],
    report: Union[str, "os.PathLike[str]"],
    *,
    config: _ConfigLike = None,
    strut: Optional[str] = None,
    smooth: bool = False,
    encoder_latency_s: Optional[float] = None,
    estimate_every: int = 1,
    compression: str = "zstd",
) -> dict[str, Any]:
    """One run of a batch (a dict of :func:`fleet_plan`): fused as :func:`fuse_file` does,
    its report written to ``report``. The GIL is released while it runs.

    Returns:
        the report: :func:`fuse_file`'s with ``run`` (the name), ``status`` (``"ok"``,
        ``"truncated"``, ``"partial"`` or ``"failed"``), ``report`` and ``notes``; a failed
        run has ``input``, ``output`` (``None``) and ``error``.

    Raises:
        InvalidParameterError, RunFileError: only for a request every run would fail the same
        (a bad option, a configuration that cannot be read); a run's own failure is its
        report.
    """

def fleet_summary(
    out_dir: Union[str, "os.PathLike[str]"],
    reports: Sequence[dict[str, Any]],
) -> tuple[list[str], list[list[Any]]]:
    """Writes ``OUT_DIR/summary.csv`` of the reports of :func:`fleet_fuse`.

    Returns:
        the columns (docs/cli.md, "summary.csv") and one row of values a report (``None``
        where the CSV field is empty).

    Raises:
        RunFileError: the file could not be written.
    """

def tune(
    run: Union["Run", str, "os.PathLike[str]"],
    *,
    strut: Optional[str] = None,
    encoder_latency_s: Optional[float] = None,
    max_evaluations: int = 300,
    force: bool = False,
    progress: Union[bool, Callable[[int, int], object], None] = None,
) -> ConfigDict:
    """Calibrates a machine once, as ``strut tune``: tunes the whole model (Q, R, the drive's
    mode, the encoder latency, the noise scale and the model error) against the run's laser
    reference, else by innovation likelihood.

    Arguments:
        run: the calibration :class:`Run`, or an MCAP file's path (``strut`` picks the strut).
        encoder_latency_s: known latency, s (then it is not estimated).
        max_evaluations: filter passes of the search (a reference search still unsettled
            restarts from its best point, as many passes at a time, up to three times, until
            a restart gains less than 1 %).
        force: return the configuration even when the search did not converge.
        progress: ``True`` for a bar over the tuning's filter passes (tqdm when installed,
            else a line on stderr every second), or a callable ``progress(done, total)``
            called after each pass (``total`` is the planned passes; ``done == total`` once at
            the end).

    Returns:
        the configuration file as a dict (:func:`save_config` writes it; ``fuse(run,
        config=...)`` applies it), with the tuning's record under ``"calibration"``.

    Raises:
        TooShortError: fewer than 100 accelerometer samples or 10 encoder fixes.
        NoConvergenceError: the search did not converge (and not ``force``).
    """

def calibrate(
    run: Union["Run", str, "os.PathLike[str]"],
    *,
    strut: Optional[str] = None,
) -> CalibrateResult:
    """Calibration at rest, as ``strut calibrate``: δa_p (the mean output at rest, m/s²), the
    physical Q from the Allan deviation of the longest segment at rest (K bounded by the last
    Allan point when white noise hides the drift), and R = step²/12 from the encoder's step.

    Arguments:
        run: a :class:`Run` or an MCAP file's path (``strut`` picks the strut: default
            ``strut``, or the file's only strut). A truncated file's intact part is used, with
            a warning.

    Returns:
        ``{"config": ..., "report": ...}``: the configuration file as a dict
        (:func:`save_config` writes the file ``strut calibrate -o`` writes) and the report of
        ``strut calibrate --json``.

    Raises:
        TooShortError: no segment at rest (encoder still within 1 µm for ±50 ms, ≥ 100
        samples). RunFileError: the file cannot be read.
    """

def load_config(path: Union[str, "os.PathLike[str]"]) -> ConfigDict:
    """Reads a configuration file (``strut tune -o``, ``strut calibrate -o``,
    :func:`save_config`; format versions 1 and 2) as a dict of its keys.

    Raises:
        RunFileError: missing, empty or unreadable. InvalidParameterError: not the schema
        (the message names the key, line and column), another version, an invalid value.
    """

def save_config(config: Union[ConfigDict, dict[str, object]], path: Union[str, "os.PathLike[str]"]) -> None:
    """Writes a configuration (missing keys take the paper's values) as a configuration file
    that ``strut fuse --config`` and :func:`load_config` read.

    Raises:
        InvalidParameterError: an unknown key (named) or an invalid value. RunFileError.
    """

def twin_best(run: "Run", calibration_seed: int = 1000) -> ConfigDict:
    """The simulator-tuned filter of the paper's table (``strut_eval::twin_best``) for a
    simulated run: tuned on the twin that made it, not on the run. For a real machine's runs
    use :func:`tune` or ``fuse``'s default ``"auto"``. Cached per process.

    Raises:
        InvalidParameterError: the run is not simulated (no ``sim.name`` metadata).
    """

def reference_errors(
    est_t_ns: ArrayLike,
    est: ArrayLike,
    ref_t_ns: ArrayLike,
    ref_values: ArrayLike,
    *,
    ref_valid: Optional[ArrayLike] = None,
    max_gap_ns: Optional[int] = None,
) -> _F64:
    """``est − reference`` at every estimate time, with the reference linearly interpolated by
    the interpolator of every accuracy the project reports (:func:`evaluate`, ``strut fuse``).

    Returns:
        float64 array like ``est``; NaN where the reference cannot be resampled (outside its
        valid samples, or across a gap longer than ``max_gap_ns``, default 20 ms).

    Raises:
        LengthMismatchError, NonMonotonicTimeError, TypeError (non-integer times).
    """

@overload
def evaluate(
    est_t_ns: Union[FuseResult, FuseResultDict, dict[str, object]],
    est: "Run",
    ref_t_ns: None = None,
    ref_values: None = None,
    *,
    smoothed: bool = False,
) -> dict[str, Optional[dict[str, Union[int, float]]]]: ...
@overload
def evaluate(
    est_t_ns: ArrayLike,
    est: ArrayLike,
    ref_t_ns: ArrayLike,
    ref_values: ArrayLike,
    *,
    ref_valid: Optional[ArrayLike] = None,
    max_gap_ns: Optional[int] = None,
) -> dict[str, Union[int, float]]:
    """Error statistics of ``est − reference`` with the reference linearly interpolated to the
    estimate times (``strut_kf::strut::metrics::compare_to_reference``).

    Called as ``evaluate(estimates, run)`` with a :func:`fuse` result and its :class:`Run`:
    the accuracy of the estimate (``strut_eval::accuracy``), position against the run's laser
    reference (gaps up to 20 ms bridged), velocity against its truth when it has one.

    Arguments:
        est_t_ns, est: estimate times (int ns) and values; or the estimates dict.
        ref_t_ns, ref_values: the reference (array form); or, in place of ``est``, the Run.
        max_gap_ns: longest gap between valid reference samples that is bridged (default:
            any).
        smoothed: with a Run, evaluate the ``smoothed_*`` columns (``fuse(smooth=True)``).

    Returns:
        dict ``n``, ``skipped``, ``mean``, ``std`` (population, mean removed: the paper's
        "STD error"), ``rms``, ``max_abs`` (SI units); with a Run, ``{"position": that dict,
        "velocity": that dict or None}`` (see :func:`strut_kf.format_table`).

    Raises:
        LengthMismatchError, NonMonotonicTimeError, TooShortError (nothing compared).
        NotFoundError: the run has no laser reference. TypeError: neither form.
    """

@final
class AccelErrorModel:
    """The accelerometer error model of eq. (1)–(3). Keywords default to an ideal sensor.

    Raises:
        InvalidParameterError: a parameter out of range (e.g. ``scale_factor <= 0``).
    """

    def __new__(
        cls,
        *,
        scale_factor: float = 1.0,
        sensitivity_nominal_v_per_mps2: Optional[float] = None,
        bias_mps2: float = 0.0,
        cross_coupling_y: float = 0.0,
        cross_coupling_z: float = 0.0,
        temp_scale_coeff_per_k: float = 0.0,
        temp_bias_coeff_mps2_per_k: float = 0.0,
        reference_temperature_k: float = 293.15,
        inclination_rad: float = 0.0,
        gravity_mps2: float = 9.80665,
        white_density_mps2_per_rthz: float = 0.0,
        bias_gm_sigma_mps2: float = 0.0,
        bias_gm_corr_time_s: float = 1.0,
        bias_random_walk_mps2_per_rts: float = 0.0,
    ) -> "AccelErrorModel": ...
    @staticmethod
    def paper_rig(dt_s: float) -> "AccelErrorModel":
        """The paper's rig: white noise σ = 0.3 m/s² a sample at interval ``dt_s``.

        Raises:
            InvalidTimeStepError.
        """
    def to_dict(self) -> dict[str, float]:
        """The parameters (the constructor's keywords)."""
    @property
    def gravity_error_mps2(self) -> float:
        """Misalignment error ``g·sin θ``, m/s²."""
    def delta_a_p_mps2(self, accel_true_mps2: float = 0.0, temperature_k: Optional[float] = None) -> float:
        """The predictable error δa_p of eq. (3), m/s² (``temperature_k`` default: reference)."""
    def measure(
        self,
        accel_true_mps2: float,
        *,
        cross_y_mps2: float = 0.0,
        cross_z_mps2: float = 0.0,
        temperature_k: Optional[float] = None,
        w_mps2: float = 0.0,
    ) -> float:
        """Forward model: the measured acceleration (m/s², nominal sensitivity).

        Raises:
            NonFiniteError, InvalidParameterError.
        """
    def correct(
        self,
        accel_meas_mps2: float,
        *,
        cross_y_mps2: float = 0.0,
        cross_z_mps2: float = 0.0,
        temperature_k: Optional[float] = None,
        w_mps2: float = 0.0,
    ) -> float:
        """Inverse model (eq. 2/3): the pre-corrected acceleration, m/s².

        Raises:
            NonFiniteError, InvalidParameterError.
        """
    def correct_array(
        self,
        accel_meas_mps2: ArrayLike,
        *,
        cross_y_mps2: float = 0.0,
        cross_z_mps2: float = 0.0,
        temperature_k: Optional[float] = None,
    ) -> _F64:
        """:meth:`correct` of a whole series at the same conditions (``w = 0``).

        Raises:
            ShapeError, NonFiniteError, InvalidParameterError.
        """

@final
class Adc:
    """A bipolar n-bit ADC (round to nearest) behind an accelerometer.

    Arguments:
        bits: 1…31. v_centre_v, v_half_range_v: input range ``centre ± half range``, V.
        sensitivity_v_per_mps2: sensor sensitivity, V per m/s² (non-zero).

    Raises:
        InvalidParameterError.
    """

    def __new__(
        cls, bits: int, v_centre_v: float, v_half_range_v: float, sensitivity_v_per_mps2: float
    ) -> "Adc": ...
    @staticmethod
    def paper_rig(sensitivity_v_per_mps2: float) -> "Adc":
        """The rig's 16-bit ±10 V DAQ (as assumed)."""
    @property
    def bits(self) -> int: ...
    @property
    def step_mps2(self) -> float: ...
    @property
    def step_v(self) -> float: ...
    @property
    def quantisation_noise_mps2(self) -> float:
        """σ of the quantisation error, ``step/√12``, m/s²."""
    @property
    def range_mps2(self) -> tuple[float, float]: ...
    def quantise_mps2(self, accel_mps2: float) -> tuple[int, bool]:
        """``(code, saturated)``. Raises: NonFiniteError."""
    def quantise_v(self, volts: float) -> tuple[int, bool]:
        """``(code, saturated)``. Raises: NonFiniteError."""
    def code_to_mps2(self, code: int) -> float: ...
    def sample_mps2(self, accel_mps2: float) -> tuple[float, bool]:
        """Quantise and reconstruct: ``(accel_mps2, saturated)``. Raises: NonFiniteError."""

@final
class Encoder:
    """An incremental encoder (round to nearest) on a ball-screw strut drive.

    Raises:
        InvalidParameterError.
    """

    def __new__(
        cls, lines_per_rev: int, quadrature_x4: bool, ratio: float, pitch_m: float
    ) -> "Encoder": ...
    @staticmethod
    def paper_rig() -> "Encoder":
        """500 ppr, 3:1 belt, 5 mm pitch: 3.33 µm a count."""
    @property
    def step_m(self) -> float: ...
    @property
    def quantisation_noise_m(self) -> float: ...
    @property
    def counts_per_rev(self) -> int: ...
    def count(self, position_m: float) -> int:
        """``round(position/step)``. Raises: NonFiniteError."""
    def position_m(self, count: int) -> float: ...
    def sample_m(self, position_m: float) -> float:
        """Quantise and reconstruct a position, m. Raises: NonFiniteError."""

def double_integrate(
    accel_mps2: ArrayLike,
    *,
    dt_s: Optional[float] = None,
    t_s: Optional[ArrayLike] = None,
    v0_mps: float = 0.0,
    p0_m: float = 0.0,
    rule: str = "trapezoid",
    rest_indices: Optional[list[int]] = None,
) -> tuple[_F64, _F64]:
    """Double integration (eq. 4–5) on a uniform (``dt_s``) or timed (``t_s``) grid.

    Arguments:
        rule: ``"trapezoid"`` or ``"simpson"``.
        rest_indices: strictly increasing sample indices where velocity is reset to zero
            (zero-velocity updates).

    Returns:
        ``(velocity_mps, position_m)``.

    Raises:
        InvalidParameterError, InvalidTimeStepError, NonFiniteError, ShapeError.
    """

def random_walk_sigma(vrw_mps2_per_rthz: float, t_s: float) -> tuple[float, float]:
    """σ of integrated white noise after ``t_s``: ``(N·√t, N·√(t³/3))`` (Fig. 4)."""

def detect_static(
    accel_mps2: ArrayLike, window: int, threshold_mps2_sq: float, min_len: int
) -> list[tuple[int, int]]:
    """Static segments ``[start, end)`` by the moving-variance detector.

    Raises:
        InvalidParameterError, NotFoundError (no static segment).
    """

def static_mean(accel_mps2: ArrayLike, segs: list[tuple[int, int]]) -> tuple[float, float, int]:
    """Mean over static segments: ``(value_mps2, std_unc_mps2, dof)``.

    Raises:
        InvalidParameterError, TooShortError.
    """

def delta_a_p_from_static(
    accel_mps2: ArrayLike, segs: list[tuple[int, int]], scale_factor: float
) -> tuple[float, float, int]:
    """δa_p of eq. (3) from static segments: ``(value_mps2, std_unc_mps2, dof)``.

    Raises:
        InvalidParameterError, TooShortError.
    """

def fit_tumble(
    angles_rad: ArrayLike, static_means_mps2: ArrayLike, gravity_mps2: float = 9.80665
) -> dict[str, object]:
    """Tumble calibration (≥ 4 positions).

    Returns:
        dict ``scale_factor``, ``bias_mps2``, ``misalignment_rad`` (each
        ``(value, std_unc, dof)``) and ``rms_residual_mps2``.

    Raises:
        LengthMismatchError, TooShortError, NotPositiveDefiniteError.
    """

def fit_against_encoder(
    accel_meas_mps2: ArrayLike, encoder_pos_m: ArrayLike, dt_s: float, stride: int
) -> dict[str, object]:
    """Scale factor and offset from a moving run against the encoder.

    Returns:
        dict ``scale_factor``, ``offset_mps2`` (each ``(value, std_unc, dof)``), ``windows``.

    Raises:
        LengthMismatchError, InvalidTimeStepError, InvalidParameterError, TooShortError.
    """

_PathLike = Union[str, "os.PathLike[str]"]
_I64 = NDArray[np.int64]
_Bool = NDArray[np.bool_]

@final
class Run:
    """One strut's run (``strut_kf::strut::run::Run``): accelerometer, encoder, optional laser
    reference and ground truth, metadata. Made by :func:`simulate`, :func:`read_run` or
    :meth:`from_arrays` / :meth:`from_pandas`. Every property returns a new NumPy copy;
    timestamps are int64 ns. Two runs compare equal when a run file would store the same:
    timestamps, validity and counts equal, the values of valid samples bit for bit, truth and
    metadata equal (the values of invalid samples are not compared; a file stores a NaN as
    0.0)."""

    @staticmethod
    def from_arrays(
        accel_t_ns: ArrayLike,
        accel_mps2: ArrayLike,
        encoder_t_ns: ArrayLike,
        encoder_position_m: ArrayLike,
        *,
        accel_valid: Optional[ArrayLike] = None,
        encoder_valid: Optional[ArrayLike] = None,
        encoder_count: Optional[ArrayLike] = None,
        reference_t_ns: Optional[ArrayLike] = None,
        reference_position_m: Optional[ArrayLike] = None,
        reference_valid: Optional[ArrayLike] = None,
        truth_t_ns: Optional[ArrayLike] = None,
        truth_position_m: Optional[ArrayLike] = None,
        truth_velocity_mps: Optional[ArrayLike] = None,
        truth_accel_mps2: Optional[ArrayLike] = None,
        accel_temperature_c: Optional[ArrayLike] = None,
        metadata: Optional[dict[str, object]] = None,
        strut: str = "strut",
    ) -> "Run":
        """A run from NumPy arrays.

        Arguments:
            accel_t_ns, accel_mps2: accelerometer times (int ns, non-decreasing) and m/s².
            encoder_t_ns, encoder_position_m: encoder times and positions, m.
            accel_valid, encoder_valid, reference_valid: masks (default all valid).
            encoder_count: raw counts (integers).
            reference_t_ns, reference_position_m: laser reference (both or neither).
            truth_t_ns, truth_position_m, truth_velocity_mps, truth_accel_mps2: ground truth
                (all four or none).
            accel_temperature_c: sensor temperature, °C.
            metadata: key/value pairs (values are stored as ``str(value)``).
            strut: strut name (MCAP topic prefix).

        A NaN or infinite sample is marked invalid whatever its mask says.

        Returns:
            The run.

        Raises:
            ShapeError: a column's length differs from its times. TypeError: float times.
            NonMonotonicTimeError: times go back. InvalidParameterError: half a stream given,
            timestamps whose median interval is below 1 µs (not ns; the message names the unit).
        """
    @staticmethod
    def from_pandas(
        accel: object,
        encoder: object = None,
        reference: object = None,
        truth: object = None,
        *,
        metadata: Optional[dict[str, str]] = None,
        strut: Optional[str] = None,
    ) -> "Run":
        """A run from DataFrames, or from the dict of :meth:`to_pandas` (see ``help()``)."""
    def to_pandas(self, absolute: bool = False) -> dict[str, _DataFrame]:
        """One DataFrame per stream (``accel``, ``encoder``, ``reference``, ``truth``)."""
    @property
    def start_ns(self) -> Optional[int]:
        """The earliest first timestamp of the run's streams, ns."""
    @property
    def strut(self) -> str: ...
    @property
    def accel_t_ns(self) -> _I64: ...
    @property
    def accel_mps2(self) -> _F64: ...
    @property
    def accel_valid(self) -> _Bool: ...
    @property
    def accel_temperature_c(self) -> Optional[_F64]: ...
    @property
    def encoder_t_ns(self) -> _I64: ...
    @property
    def encoder_position_m(self) -> _F64: ...
    @property
    def encoder_valid(self) -> _Bool: ...
    @property
    def encoder_count(self) -> Optional[NDArray[np.int64]]: ...
    @property
    def reference_t_ns(self) -> Optional[_I64]: ...
    @property
    def reference_position_m(self) -> Optional[_F64]: ...
    @property
    def reference_valid(self) -> Optional[_Bool]: ...
    @property
    def truth_t_ns(self) -> Optional[_I64]: ...
    @property
    def truth_position_m(self) -> Optional[_F64]: ...
    @property
    def truth_velocity_mps(self) -> Optional[_F64]: ...
    @property
    def truth_accel_mps2(self) -> Optional[_F64]: ...
    @property
    def metadata(self) -> dict[str, str]: ...
    def __eq__(self, other: object, /) -> bool: ...

def simulate(
    preset: str = "gao2007",
    seed: int = 0,
    *,
    duration_s: Optional[float] = None,
    **overrides: object,
) -> Run:
    """Runs the seeded digital twin of the rig (``strut_sim::simulate``); the same preset,
    overrides and seed give a bit-identical run.

    Arguments:
        preset: one of :func:`presets` (``"gao2007"``, ``"inclined_compliant"``, ``"ideal"``).
        seed: seed of every random stream.
        duration_s: length of the run, s: the preset's motion cycle repeated as many whole
            times as fit before its settle time, then rest (``strut simulate --duration-s``).
        overrides: ``accel_rate_hz``, ``encoder_rate_hz``, ``laser_rate_hz`` (Hz);
            ``encoder_latency_s``; ``accel_dropout_probability``,
            ``encoder_dropout_probability``; ``compliance_hz`` (enables the drive compliance
            at that natural frequency), ``compliance`` (bool); ``backlash_m`` (0 disables);
            ``laser`` (bool), ``laser_noise_sigma_m``; ``accel_bias_mps2``,
            ``accel_white_density`` (m/s²/√Hz); ``settle_time_s``; ``strut`` (name).

    Returns:
        The run, with truth and (unless disabled) the laser reference; its metadata records
        the whole configuration and the seed.

    Raises:
        InvalidParameterError: unknown preset or override key, a value out of range, the
            motion out of the travel, too many samples. TypeError: a value of the wrong type.
    """

def presets() -> list[str]:
    """The names of the simulator presets.

    Returns:
        The names, the paper's rig (``"gao2007"``) first.
    """

def read_run(
    path: _PathLike,
    strut: str = "strut",
    *,
    allow_truncated: bool = False,
    ros2_map: Optional[_PathLike] = None,
    accel_topic: Optional[str] = None,
    accel_axis: Optional[str] = None,
    encoder_topic: Optional[str] = None,
    joint: Optional[str] = None,
    encoder_index: Optional[int] = None,
    encoder_scale: Optional[float] = None,
    reference_topic: Optional[str] = None,
    reference_joint: Optional[str] = None,
    reference_index: Optional[int] = None,
    reference_scale: Optional[float] = None,
    stamp: Optional[str] = None,
    strict: bool = False,
) -> Union[Run, HexapodRun]:
    """Reads one strut's run from an MCAP run file (``strut_io::read_run``,
    ``docs/mcap-schema.md``), or a hexapod file's whole run.

    Arguments:
        path: the file.
        strut: which strut (topic prefix ``/<strut>/``).
        allow_truncated: return the intact part of a file that breaks in the middle, with a
            ``UserWarning`` saying where it broke (``--allow-truncated``).
        ros2_map, accel_topic, accel_axis, encoder_topic, joint, encoder_index, encoder_scale,
            reference_topic, reference_joint, reference_index, reference_scale, stamp, strict:
            read a ROS 2 bag (an ``.mcap`` file or a ``ros2 bag record`` directory) through
            this mapping, as ``strut``'s ``--ros2-map FILE``, ``--accel-topic``,
            ``--accel-axis`` (``"x"``, ``"-y"``, ``"a,b,c"``), ``--encoder-topic``,
            ``--joint``, ``--encoder-index``, ``--encoder-scale`` (m per unit),
            ``--reference-*``, ``--stamp`` (``"header"`` or ``"log_time"``) and ``--strict``
            (a stamp that goes backwards is an error, else it is dropped and counted) do
            (``docs/ros2.md``). Without any of them, ``path`` is a strut run
            file.

    Returns:
        The run: timestamps, validity, counts and the values of valid samples bit for bit as
        written; an invalid sample's NaN value comes back as 0.0. A bag's run records the
        mapping in its metadata (``ros2.*``); its dropped or invalid samples are said in a
        ``UserWarning``. A hexapod file (``strut simulate --preset hexapod-…``) read without
        ``strut`` gives a :class:`HexapodRun` (six legs, geometry, tracker, truth);
        ``strut="leg1"`` … ``"leg6"`` reads one leg as a :class:`Run`.

    Raises:
        RunFileError: the file is missing, empty, not MCAP, truncated, holds a malformed
            message or no such strut (the message lists the struts there are); a bag topic of
            the wrong type, a topic or joint the bag lacks; a hexapod file without a leg or
            its geometry.
        InvalidParameterError: a ROS 2 mapping that is incomplete or wrong.
    """

def read_hexapod_run(path: _PathLike) -> HexapodRun:
    """Reads a hexapod file (``strut_io::hexapod::read_hexapod``; :func:`read_run` of a
    hexapod file does the same).

    Arguments:
        path: the MCAP file (``strut simulate --preset hexapod-…``, ``strut fuse`` of one).

    Returns:
        The :class:`HexapodRun`.

    Raises:
        RunFileError: missing, not MCAP, without a leg ``leg1`` … ``leg6`` or without the
            geometry in its metadata (the message names the missing key), a pose message that
            cannot be decoded.
    """

@final
class HexapodRun:
    """A hexapod machine's recorded (or simulated) run (``strut_kf::hexapod::run::HexapodRun``):
    its six legs (each a strut :class:`Run`), the geometry, the 6-DoF tracker and the true
    pose when present. SI units; timestamps int64 ns on the run clock; quaternions
    ``[x, y, z, w]`` (platform to base frame). Made by :func:`read_run` or
    :func:`read_hexapod_run` of a hexapod file; :func:`fuse_hexapod` fuses it,
    :func:`calibrate_hexapod` calibrates its legs. Every property returns a new copy."""

    @property
    def legs(self) -> list[Run]:
        """The six legs ``leg1`` … ``leg6`` in leg order, each a strut :class:`Run` (its
        encoder reads the leg's extension from its home length, m)."""
    @property
    def geometry(self) -> dict[str, Any]:
        """The geometry (the file's metadata): ``name``, ``base_m`` ``(6, 3)`` base joints
        (base frame, m), ``platform_m`` ``(6, 3)`` platform joints (platform frame, m),
        ``home_position_m`` ``(3,)``, ``home_quat_xyzw`` ``(4,)``, ``home_length_m`` ``(6,)``,
        ``sensor_offset_m`` ``(6,)`` (each accelerometer's distance from its platform joint
        along the leg, m) and ``tool_offset_m`` ``(3,)`` (the tool point, platform frame, m)."""
    @property
    def kinematics(self) -> Hexapod:
        """The geometry's kinematics, a :class:`Hexapod`.

        Raises:
            InvalidParameterError, ArchitecturallySingularError: joints that make no hexapod.
        """
    @property
    def tracker(self) -> Optional[dict[str, NDArray[Any]]]:
        """The 6-DoF tracker's poses, or None: ``t_ns`` (int64), ``position_m`` ``(n, 3)``
        (platform origin, base frame, m), ``quat_xyzw`` ``(n, 4)``, ``valid`` (bool)."""
    @property
    def truth(self) -> Optional[dict[str, NDArray[Any]]]:
        """The true platform pose (simulated runs), or None: as :attr:`tracker`."""
    @property
    def metadata(self) -> dict[str, str]:
        """The file's metadata other than the geometry."""

def fuse_hexapod(
    run: Union[HexapodRun, _PathLike],
    config: Union[_PathLike, Sequence[Union[dict[str, Any], _PathLike]]],
) -> dict[str, Any]:
    """Fuses a hexapod run: six leg filters in lockstep, forward kinematics every step
    (``strut_io::hexapod::fuse_hexapod``, what ``strut fuse HEX.mcap --config DIR`` runs).

    Arguments:
        run: a :class:`HexapodRun`, or a hexapod file's path.
        config: a folder holding ``leg1.json`` … ``leg6.json`` (``strut hexapod-calibrate
            RUN -o DIR``), or a sequence of six leg configurations in leg order, each a dict
            of the configuration file's keys (:func:`calibrate_hexapod`'s) or a file's path.

    Returns:
        A dict of NumPy arrays, one row a pose: ``t_ns`` (int64, ns), ``position_m``
        ``(n, 3)`` (platform origin, base frame, m), ``quat_xyzw`` ``(n, 4)``, ``twist``
        ``(n, 6)`` (``[v m/s, ω rad/s]``, base frame), ``covariance`` ``(n, 6, 6)`` (of
        ``[t m, δθ rad]``, base frame), ``position_sigma_m`` ``(n, 3)`` (square roots of its
        position diagonal, m), ``flags`` (uint16, bits of ``flag_names``: ``leg_degraded``,
        ``leg_missing``, ``fk_failed``), ``flag_names``; ``legs``: each leg's estimate, a
        dict of ``(n, 6)`` arrays ``position_m`` (extension from home, m), ``velocity_mps``,
        ``sigma_position_m`` (m), ``flags`` (uint16, the strut ``FLAG_*`` bits); ``report``:
        what ``strut fuse --json`` prints (``poses``, ``flagged`` per flag name, ``fused`` and
        ``encoder_only`` tool-point errors against the truth after the first 0.5 s: dicts of
        ``poses``, ``position_rms_m``, ``orientation_rms_rad``, ``within_chi2_95``, or None
        without a truth); ``tool_error``, ``encoder_only_tool_error``: the tool-point error of
        each fused pose and of FK of the encoders alone against the truth, else the tracker
        (``tool_error_reference`` says which: ``"truth"``, ``"tracker"``, or None without
        either; dicts of ``t_ns``, ``position_m`` ``(n, 3)`` m, ``rotation_rad`` ``(n, 3)``
        rad, ``mahalanobis2`` (NaN without a covariance)), or None without either.

    Raises:
        TypeError: ``run`` is a strut's :class:`Run`; ``config`` is one dict or of another
            type.
        InvalidParameterError: not six configurations, a folder that is not one, an invalid
            configuration.
        RunFileError: a path that is not a hexapod file (the message says which key it
            lacks), a missing or broken ``legN.json``.
    """

def calibrate_hexapod(
    run: Union[HexapodRun, _PathLike],
    max_evaluations: Optional[int] = None,
    *,
    progress: Union[bool, Callable[[int, int], object], None] = None,
) -> list[dict[str, Any]]:
    """Calibrates each leg of a hexapod calibration run against its tracker-derived reference
    (``strut_io::hexapod::calibrate_hexapod``, what ``strut hexapod-calibrate RUN -o DIR``
    runs).

    Arguments:
        run: a :class:`HexapodRun` with a tracker, or a hexapod file's path.
        max_evaluations: most filter passes of each leg's search (``--max-evaluations``);
            ``None``: strut-io's default (120), as the CLI's.
        progress: ``True`` for a bar over the six tunings' filter passes (tqdm when
            installed, else a line on stderr every second), or a callable ``progress(done,
            total)`` called after each pass (``done == total`` once at the end).

    Returns:
        Six configuration dicts (the file's keys), leg 1 first: :func:`fuse_hexapod` takes
        the list; ``save_config(configs[i], DIR / f"leg{i + 1}.json")`` writes the folder
        ``strut fuse --config DIR`` reads.

    Raises:
        TypeError: ``run`` is a strut's :class:`Run`.
        NotFoundError: the run has no tracker.
        RunFileError: a path that is not a hexapod file.
        NoConvergenceError, TooShortError, InvalidParameterError: a leg that cannot be tuned.
    """

def write_run(
    path: _PathLike,
    run: Run,
    estimates: Union[FuseResult, dict[str, object], None] = None,
    compression: str = "zstd",
) -> int:
    """Writes a run, and optionally the estimates of :func:`fuse` on ``/<strut>/estimate``,
    to a new MCAP file (``strut_io::write_run``, ``write_run_with_estimates``).

    Arguments:
        path: the file (created or replaced).
        run: the run.
        estimates: a :func:`fuse` result (``t_ns``, ``position_m``, ``velocity_mps``,
            ``accel_bias_mps2``, ``sigma_position_m``, ``sigma_velocity_mps``, and when
            present ``innovation_m``, ``nis``, ``flags``).
        compression: ``"zstd"``, ``"lz4"`` or ``"none"``.

    Returns:
        The number of messages written.

    Raises:
        RunFileError: the file cannot be created or written. InvalidParameterError: unknown
        compression, an estimates dict without a column. ShapeError: columns of differing
        length.
    """

@final
class PaperTable:
    """The paper's accuracy table on the twin (``strut_eval::paper_table``); ``str()`` is the
    markdown table (with the paper's published figures for ``gao2007``)."""

    @property
    def preset(self) -> str: ...
    @property
    def seeds(self) -> list[int]: ...
    @property
    def calibration_seed(self) -> int: ...
    @property
    def rows(self) -> list[dict[str, object]]:
        """One dict a method: ``name``, ``paper_std_mm`` (or None) and ``pos_std_mm``,
        ``pos_rms_mm``, ``pos_max_mm``, ``vel_std_mmps``, ``vel_rms_mmps``, ``vel_max_mmps``,
        each ``{"mean", "ci95"}`` over the seeds (mm, mm/s)."""
    @property
    def best(self) -> ConfigDict:
        """The twin-tuned forward configuration (:func:`twin_best`), every field."""
    @property
    def best_smooth(self) -> ConfigDict:
        """The twin-tuned smoothing configuration of the table's smoothed row."""
    def to_dict(self) -> dict[str, object]:
        """Everything above as one dict.

        Returns:
            ``preset``, ``seeds``, ``calibration_seed``, ``rows``, ``best``, ``best_smooth``.
        """

def paper_table(
    preset: str = "gao2007",
    seeds: Union[int, Sequence[int], None] = None,
    *,
    calibration_seed: int = 1000,
    progress: Union[bool, Callable[[int, int], object], None] = None,
) -> PaperTable:
    """The paper's table (Sec. IV) on the twin: raw / pre-corrected inertial, encoder only,
    the paper's KF on raw and pre-corrected data, the project's best forward and smoothed
    filters, each over many seeds (mean ± 95 % CI). Runs on all cores.

    Arguments:
        preset: the twin's preset.
        seeds: a number ``N`` (seeds ``0..N-1``, default 20) or the list of seeds.
        calibration_seed: seed of the run the best filters are tuned on (not evaluated).
        progress: ``True`` for a bar over the seeds (tqdm when installed, else stderr lines),
            or a callable ``progress(done, total)`` (called from worker threads).

    Returns:
        The table.

    Raises:
        InvalidParameterError: unknown preset. NotFoundError: no seed.
    """

def q_sweep(run: Run, q0s: Optional[Sequence[float]] = None) -> dict[str, _F64]:
    """The data of the paper's Fig. 7 (``strut_eval::q_sweep``): the paper's filter on the
    pre-corrected run for each ``Q(0)``.

    Arguments:
        run: a run with truth.
        q0s: the ``Q(0)`` values, m²/s⁴ (default the paper's 100², 1², 0.01²).

    Returns:
        dict ``q0s`` ``(k,)``, ``t_ns`` ``(n,)``, ``true_velocity_mps`` ``(n,)`` and
        ``velocity_mps`` ``(k, n)``.

    Raises:
        NotFoundError: the run has no truth or no rest segment.
    """

def inertial_only(run: Run) -> dict[str, NDArray[np.generic]]:
    """Pure inertial position and velocity (eq. 4–5; ``strut_eval::inertial_only``):
    trapezoidal double integration from rest at the first valid encoder position.

    Arguments:
        run: the run.

    Returns:
        dict ``t_ns`` (int64), ``position_m``, ``velocity_mps``.

    Raises:
        NotFoundError: no valid accelerometer or encoder sample.
    """

def precorrect(run: Run) -> tuple[Run, tuple[float, float]]:
    """The run with δa_p of eq. (3), estimated from the accelerometer at rest, removed
    (``strut_eval::precorrect``).

    Arguments:
        run: the run.

    Returns:
        ``(corrected_run, (delta_a_p_mps2, std_unc_mps2))``.

    Raises:
        NotFoundError: the run has no segment at rest.
    """

def rest_segments(
    run: Run, window_s: float = 0.05, tolerance_m: float = 1e-6, min_len: int = 100
) -> list[tuple[int, int]]:
    """The accelerometer index ranges ``[start, end)`` where the strut stood still (the
    encoder within ``tolerance_m`` for ``±window_s``), as ``strut calibrate`` finds them."""
