"""The notebook-style example runs, as a user would run it, and writes its figures."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_analysis_example_runs_quickly_and_writes_its_figures(tmp_path):
    pytest.importorskip("pandas")
    pytest.importorskip("matplotlib")
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "analysis.py"), "--out", str(tmp_path),
         "--quick"],
        capture_output=True, text=True, timeout=600, env=env, cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in ("fig6.png", "errors.png", "allan.png", "machine.json"):
        assert (tmp_path / name).stat().st_size > 100, name
    assert "FuseResult(" in proc.stdout and "tuned on the reference" in proc.stdout
    assert "Warning" not in proc.stderr, proc.stderr
