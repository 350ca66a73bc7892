"""Progress of long work (``progress=`` of :func:`strut_kf.paper_table`, :func:`strut_kf.tune`,
:func:`strut_kf.fuse`, :func:`strut_kf.fuse_file` and :func:`strut_kf.fleet.fuse_many`): a tqdm
bar when tqdm is installed, else a line on stderr now and then, or the caller's own callback.
A tuning's total (its planned filter passes) comes with every update, so the bar takes it from
there."""

from __future__ import annotations

import importlib
import sys
import threading
import time
from typing import Any, Callable, Union

ProgressArg = Union[bool, Callable[[int, int], object], None]


class Reporter:
    """``update(done, total)`` from any thread; ``close()`` once at the end."""

    def __init__(self, progress: ProgressArg, total: int, desc: str, unit: str = "seed") -> None:
        self._lock = threading.Lock()
        self._callback: Callable[[int, int], object] | None = None
        self._bar: Any = None
        self._last = 0.0
        self._desc = desc
        self._text = False
        if callable(progress):
            self._callback = progress
        elif progress:
            try:
                tqdm = importlib.import_module("tqdm")
                self._bar = tqdm.tqdm(total=total, desc=desc, unit=unit)
            except ImportError:
                self._text = True

    def update(self, done: int, total: int) -> None:
        with self._lock:
            if self._callback is not None:
                self._callback(done, total)
            elif self._bar is not None:
                if total and self._bar.total != total:
                    self._bar.total = total
                self._bar.update(done - self._bar.n)
            elif self._text and (time.monotonic() - self._last > 1.0 or done == total):
                self._last = time.monotonic()
                print(f"{self._desc}: {done}/{total}", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
