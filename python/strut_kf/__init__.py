"""strut_kf — machine-strut length from a low-cost accelerometer fused with the strut encoder.

The Python face of the Rust crate ``strut-kf`` (the paper's Kalman filter, Sec. IV, and the
machinery around it). Everything here is implemented in Rust (``strut_kf._native``); this
module only re-exports it by name, plus ``format_table`` (plain-text tables) and the optional
``strut_kf.plot`` (matplotlib figures). Units are SI everywhere (m, m/s, m/s², s; timestamps in
integer nanoseconds, int64 in every output). ``help()`` on any function shows its arguments,
returns and raised errors (the native functions' own docstrings); ``_native.pyi`` types them for
type checkers. pandas is optional (``strut_kf[pandas]``): ``Run.to_pandas``,
``Run.from_pandas`` and ``FuseResult.to_pandas`` import it when called.
"""

# Every public name of the native module, under its own name: the list is the module's own
# (``_native.__all__``), not a copy kept here, so a function, flag or error class added in Rust
# reaches ``strut_kf`` without an edit of this file.
from strut_kf import _native, _types
from strut_kf._native import *  # noqa: F403
from strut_kf._native import __version__ as __version__
from strut_kf._format import format_table as format_table
from strut_kf._types import (
    CalibrateReport as CalibrateReport,
    CalibrateResult as CalibrateResult,
    CalibrationDict as CalibrationDict,
    ConfigDict as ConfigDict,
    CountersDict as CountersDict,
    EstimatesDict as EstimatesDict,
    FuseReport as FuseReport,
    FuseResultDict as FuseResultDict,
    NoiseTermDict as NoiseTermDict,
    ProcessNoiseDict as ProcessNoiseDict,
)

__all__ = sorted([*_native.__all__, "format_table", *_types.__all__])
