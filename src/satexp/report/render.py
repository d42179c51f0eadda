"""Render the report's numbers into ``OUT/report.md`` and one self-contained ``OUT/report.html``.

Templates are Jinja2 (package data, ``satexp/report/templates/``); the Markdown becomes HTML through the
``markdown`` package, and every PNG is embedded in the page as a ``data:`` URI, so the HTML file alone shows
everything.
"""

from __future__ import annotations

import base64
import os
import re
from pathlib import Path
from typing import Any

from . import adapter
from .fmt import cell as _cell, fmt

TEMPLATES = Path(__file__).resolve().parent / "templates"


def _fmt(v: Any) -> str:
    if isinstance(v, str):
        return v
    return fmt(float(v)) if isinstance(v, (int, float)) and not isinstance(v, bool) else fmt(v)


def _env() -> Any:
    import jinja2

    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)), autoescape=False,
                             undefined=jinja2.StrictUndefined, keep_trailing_newline=True)
    env.filters["fmt"] = _fmt
    env.filters["cell"] = _cell
    return env


def markdown_text(numbers: dict[str, Any], html: bool = False) -> str:
    """The report as Markdown (``html``: the variant the HTML page is made from, without SVG links)."""
    from .._version import __version__

    meta = numbers["meta"]
    args = []
    if meta["sets"]:
        args += [f"--set {s}" for s in meta["sets"]]
    cmd = f"satexp report --seeds {meta['seeds'][0]}:{meta['seeds'][1]}" + "".join(" " + a for a in args)
    return str(_env().get_template("report.md.j2").render(
        meta=meta, claims=numbers["claims"], actuators=numbers.get("actuators"),
        gain_study=numbers["gain_study"], plots=numbers.get("plots", []), rule=numbers["rule"],
        pending=adapter.PENDING, version=__version__, command=cmd, html=html))


def _write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def render(numbers: dict[str, Any], out: Path) -> list[str]:
    """Write ``report.md`` and ``report.html`` into ``out``; returns their names (relative to ``out``)."""
    import markdown

    _write(out / "report.md", markdown_text(numbers))
    body = markdown.markdown(markdown_text(numbers, html=True), extensions=["tables"], output_format="html")

    def embed(m: re.Match[str]) -> str:
        f = out / m.group(1)
        data = base64.b64encode(f.read_bytes()).decode("ascii")
        return f'src="data:image/png;base64,{data}"'

    body = re.sub(r'src="(img/[^"]+\.png)"', embed, body)
    page = _env().get_template("page.html.j2").render(body=body)
    _write(out / "report.html", page)
    return ["report.md", "report.html"]
