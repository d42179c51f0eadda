"""A generated block between two marker lines of a Markdown document (``satexp claims``, ``satexp verdicts``)."""

from __future__ import annotations

import re
from pathlib import Path


def _pattern(begin: str, end: str) -> re.Pattern[str]:
    return re.compile(re.escape(begin) + r".*?" + re.escape(end), re.S)


def current(doc: Path, begin: str, end: str) -> str | None:
    """The block now in ``doc`` (markers included), or None (no markers, or no file)."""
    text = doc.read_text(encoding="utf-8") if doc.exists() else ""
    m = _pattern(begin, end).search(text)
    return m.group(0) if m else None


def put(doc: Path, begin: str, end: str, block: str) -> str:
    """Replace the block in ``doc`` with ``block`` (which carries the markers); append it when absent.

    Returns
    -------
    str
        ``block``.
    """
    text = doc.read_text(encoding="utf-8") if doc.exists() else ""
    pat = _pattern(begin, end)
    if pat.search(text):
        text = pat.sub(lambda _m: block, text)
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    doc.write_text(text, encoding="utf-8")
    return block
