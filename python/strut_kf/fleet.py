"""Many runs at once: reprocess a fleet's recordings on a Dask cluster, or on local threads.

``fuse_many(paths, config, out_dir)`` fuses every run that ``paths`` names (files, directories
walked for ``*.mcap``, patterns such as ``"runs/**/*.mcap"``) into ``out_dir``, exactly as
``strut fuse PATHS... -o OUT_DIR/`` does: the same plan, the same outputs
(``OUT_DIR/<name>.fused.mcap``, ``OUT_DIR/<name>.report.json``, ``OUT_DIR/summary.csv``), the
same reports. The planning, each run and the summary are the native ``strut_io::fleet``
(``fleet_plan``, ``fleet_fuse``, ``fleet_summary``); this module only schedules the runs, one
task a file, and builds the DataFrame.

Given a ``dask.distributed.Client``, the runs are tasks on its workers (every worker must see
the input and output paths: one machine, or a shared file system). Without one, they run on a
local thread pool: the native call releases the GIL, so threads run in parallel.

Needs the optional extra ``strut-kf[fleet]`` (pandas, and Dask for a cluster);
``import strut_kf`` and ``import strut_kf.fleet`` work without it.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from typing import TYPE_CHECKING, Any, Optional, Protocol, Union

from strut_kf import _native
from strut_kf._progress import ProgressArg, Reporter

if TYPE_CHECKING:
    import pandas

__all__ = ["fuse_many", "plan"]

PathLike = Union[str, "os.PathLike[str]"]

_EXTRA = "pip install 'strut-kf[fleet]'"


class _Client(Protocol):
    """What ``fuse_many`` uses of a ``dask.distributed.Client``."""

    def map(self, func: Any, *iterables: Any, **kwargs: Any) -> Any: ...

    def gather(self, futures: Any) -> Any: ...


def _pandas() -> Any:
    try:
        import pandas
    except ImportError as e:
        raise ImportError(
            f"strut_kf.fleet.fuse_many returns a pandas DataFrame and needs pandas: {_EXTRA}"
        ) from e
    return pandas


def _paths(paths: Union[PathLike, Sequence[PathLike]]) -> list[str]:
    if isinstance(paths, (str, os.PathLike)):
        return [os.fspath(paths)]
    return [os.fspath(p) for p in paths]


def plan(paths: Union[PathLike, Sequence[PathLike]], out_dir: PathLike) -> list[dict[str, str]]:
    """The runs a batch holds, without fusing anything: one dict a run with ``name`` (its path
    relative to the directory or pattern given, less ``.mcap``), ``input``, ``output`` and
    ``report``.

    Raises:
        RunFileError: a path that does not exist (and is no pattern), a pattern that matches
        nothing, a directory without a ``.mcap`` file, an output directory that is a file.
        InvalidParameterError: two inputs that would write the same output, an output that
        is an input.
    """
    return _native.fleet_plan(_paths(paths), os.fspath(out_dir))


def _fuse_task(run: dict[str, str], options: dict[str, Any]) -> dict[str, Any]:
    """One task: one run (module level, so that a process worker can unpickle it)."""
    return _native.fleet_fuse(run["name"], run["input"], run["output"], run["report"],
                              **options)


def fuse_many(
    paths: Union[PathLike, Sequence[PathLike]],
    config: Union[str, "os.PathLike[str]", dict[str, Any], None],
    out_dir: PathLike,
    client: Optional[_Client] = None,
    *,
    jobs: Optional[int] = None,
    strut: Optional[str] = None,
    smooth: bool = False,
    encoder_latency_s: Optional[float] = None,
    estimate_every: int = 1,
    compression: str = "zstd",
    progress: ProgressArg = None,
) -> "pandas.DataFrame":
    """Fuses every run ``paths`` names into ``out_dir`` and returns one row a run.

    Arguments:
        paths: run files, directories (walked for ``*.mcap``) and patterns, or one of them.
        config: ``"auto"`` (also ``None``), ``"paper"``, a configuration file or dict, as
            :func:`strut_kf.fuse_file`.
        out_dir: the output directory (created).
        client: a ``dask.distributed.Client``: one task a file on its workers. ``None``: a
            local thread pool of ``jobs`` threads (default: the available cores).
        strut, smooth, encoder_latency_s, estimate_every, compression: as
            :func:`strut_kf.fuse_file`, for every run.
        progress: ``True`` for a bar over the runs (tqdm when installed, else stderr lines),
            or a callable ``progress(done, total)``, called as each run ends.

    Returns:
        a DataFrame with the columns of ``summary.csv`` (docs/cli.md), in the plan's order:
        ``run``, ``status`` (``ok``, ``truncated``, ``partial``, ``failed``), ``error``, the
        counts, counters, NIS and accuracy. A run that failed is a row with its error; the
        others are fused all the same.

    Raises:
        ImportError: pandas is missing (the ``fleet`` extra).
        RunFileError, InvalidParameterError: as :func:`plan`; a bad option or configuration
        (every run would fail the same). With a client, what its ``gather`` raises (a worker
        that died).
    """
    pd = _pandas()
    if jobs is not None and jobs < 1:
        raise _native.InvalidParameterError(f"jobs must be at least 1, got {jobs}")
    runs = plan(paths, out_dir)
    options: dict[str, Any] = {
        "config": os.fspath(config) if isinstance(config, os.PathLike) else config,
        "strut": strut,
        "smooth": smooth,
        "encoder_latency_s": encoder_latency_s,
        "estimate_every": estimate_every,
        "compression": compression,
    }
    reports: list[dict[str, Any]] = [{} for _ in runs]
    bar = Reporter(progress, len(runs), "fuse_many", unit="run")
    try:
        if client is not None:
            futures = client.map(_fuse_task, runs, options=options, pure=False)
            if progress:
                import distributed

                # distributed's as_completed is untyped; the futures come back as they end.
                dask_completed: Any = distributed.as_completed
                for done, _ in enumerate(dask_completed(futures), start=1):
                    bar.update(done, len(runs))
            reports = list(client.gather(futures))
        else:
            workers = jobs or os.cpu_count() or 1
            with ThreadPoolExecutor(max_workers=min(workers, max(len(runs), 1))) as pool:
                index = {pool.submit(_fuse_task, run, options): i for i, run in enumerate(runs)}
                for done, fut in enumerate(as_completed(index), start=1):
                    reports[index[fut]] = fut.result()
                    bar.update(done, len(runs))
    finally:
        bar.close()
    columns, rows = _native.fleet_summary(os.fspath(out_dir), reports)
    df: pandas.DataFrame = pd.DataFrame(rows, columns=columns)
    return df
