"""How the report prints a number and a statistic: the one format shared by the tables and the pages."""

from __future__ import annotations

import math
from typing import Any


def fmt(v: Any) -> str:
    """A number as ``satexp show`` and ``satexp sweep-report`` print it (``.4g``; ``-`` for none)."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def cell(st: Any) -> str:
    if not st:
        return "-"
    if isinstance(st, dict) and "mean" in st:
        if st.get("n", 1) == 0:
            return "diverged"
        text = f"{fmt(st['mean'])} [{fmt(st['lo'])}, {fmt(st['hi'])}]"
        if st.get("n", 0) < st.get("n_runs", 0):  # diverged or failed seeds are left out of the mean: say so
            text += f" (over {st['n']} of {st['n_runs']} seeds)"
        return text
    return str(st)
