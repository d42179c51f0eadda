"""The seed syntax of specs and the command line: one seed (``"appendix"`` or an integer >= 0) or a range ``A:B``.

It sits in :mod:`satexp.experiments` (below :mod:`satexp.runs`) because a spec's ``[tune]`` table names
seed ranges too; :mod:`satexp.runs.request` re-exports both functions.
"""

from __future__ import annotations

import re

from ..errors import SatexpError


def parse_seed(text: str) -> int | str:
    """``"appendix"`` or a non-negative integer.

    Raises
    ------
    SatexpError
    """
    if text == "appendix":
        return "appendix"
    try:
        s = int(text)
    except ValueError:
        raise SatexpError(f"--seed {text!r}: expected a non-negative integer or 'appendix'") from None
    if s < 0:
        raise SatexpError(f"--seed {text!r}: expected a non-negative integer or 'appendix'")
    return s


def parse_seed_range(text: str) -> range:
    """``A:B`` -> seeds A, A+1, ..., B-1 (a :class:`range`: nothing per seed is built, whatever B is).

    Raises
    ------
    SatexpError
        Malformed or empty range.
    """
    m = re.fullmatch(r"\s*(\d+)\s*:\s*(\d+)\s*", text)
    if not m:
        raise SatexpError(f"--seeds {text!r}: expected A:B with integers 0 <= A < B (seeds A..B-1)")
    a, b = int(m.group(1)), int(m.group(2))
    if b <= a:
        raise SatexpError(f"--seeds {text!r}: empty seed range (A:B runs seeds A..B-1, so B must be > A)")
    return range(a, b)
