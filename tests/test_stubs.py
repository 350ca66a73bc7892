"""The type stubs of the native module agree with it (mypy's stubtest), and type-check."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import strut_kf
import strut_kf._native as native
import strut_kf._types


def test_stubtest_clean():
    proc = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "strut_kf._native"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_package_is_typed():
    pkg = Path(strut_kf.__file__).parent
    assert (pkg / "py.typed").exists()
    assert (pkg / "_native.pyi").exists()


# Names of the Python layer (not in the native module).
# The pure-Python names: the table formatter and the typed dicts of `_types`.
PYTHON_ONLY = {"format_table", *strut_kf._types.__all__}


def test_all_reexports_the_native_module():
    assert sorted(set(strut_kf.__all__) - PYTHON_ONLY) == sorted(native.__all__)
    for name in native.__all__:
        assert getattr(strut_kf, name) is getattr(native, name)
    for name in PYTHON_ONLY:
        assert callable(getattr(strut_kf, name))


def test_typed_dicts_name_every_key_of_what_they_describe(tmp_path):
    """The TypedDicts are kept by hand: this checks them against real results."""
    run = strut_kf.simulate("gao2007", seed=2)
    res = strut_kf.fuse(run, config="paper", smooth=True)
    hints = strut_kf.FuseResultDict.__annotations__
    assert set(res) == set(hints), set(res) ^ set(hints)  # dict-style access, one release
    assert set(res.to_dict()) == set(hints)
    assert set(res.estimates) == set(strut_kf.EstimatesDict.__annotations__)
    assert set(res["counters"]) == set(strut_kf.CountersDict.__annotations__)
    assert set(res["counters"]) == set(strut_kf.COUNTER_NAMES)
    assert set(res["report"]) <= set(strut_kf.FuseReport.__annotations__)
    assert set(res["config"]) <= set(strut_kf.ConfigDict.__annotations__)


def test_exception_hierarchy():
    for name in native.__all__:
        obj = getattr(native, name)
        if isinstance(obj, type) and issubclass(obj, Exception):
            assert issubclass(obj, strut_kf.StrutError)
            assert issubclass(obj, ValueError)
            assert obj.__module__ == "strut_kf._native"


def test_main_runs():
    proc = subprocess.run(
        [sys.executable, "-m", "strut_kf"], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    assert "STD error" in proc.stdout
