"""Plain-text tables of evaluation results (no pandas)."""

from __future__ import annotations

from typing import Any, Mapping, Optional

_STATS = ("n", "mean", "std", "rms", "max_abs")


def format_table(accuracy: Mapping[str, Any], title: Optional[str] = None) -> str:
    """The accuracy dict of :func:`strut_kf.evaluate` (``evaluate(estimates, run)``) as an
    aligned text table: one row per quantity (position in mm, velocity in mm/s), columns
    ``n``, ``mean``, ``std``, ``rms``, ``max_abs``. A dict of such dicts (name → accuracy) gives
    one block of rows per name.
    """
    if "position" in accuracy:
        groups: Mapping[str, Any] = {"": accuracy}
    else:
        groups = accuracy
    rows = [["method", "quantity", *_STATS]]
    for name, acc in groups.items():
        for quantity, unit, scale in (("position", "mm", 1e3), ("velocity", "mm/s", 1e3)):
            s = acc.get(quantity)
            if s is None:
                continue
            rows.append(
                [str(name), f"{quantity} ({unit})", str(s["n"]),
                 *(f"{s[k] * scale:.4g}" for k in _STATS[1:])]
            )
    if not any(r[0] for r in rows[1:]):
        rows = [r[1:] for r in rows]
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = [
        "  ".join(c.ljust(w) if i < 2 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths)))
        for r in rows
    ]
    lines.insert(1, "  ".join("-" * w for w in widths))
    if title:
        lines.insert(0, title)
    return "\n".join(lines)
