"""cffi build script (API mode) for the C core -> extension ``satexp._sx``.

Layer 1 of 3 (argon2-cffi style): this script; layer 2 is the generated
``satexp._sx`` module; layer 3 is the small Pythonic API in
:mod:`satexp.engines.cbinding`.  Run by ``make binding``; the declarations are taken
from ``csrc/satexp.h`` itself so the binding never drifts from the header.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import sys
from pathlib import Path

from cffi import FFI

ROOT = Path(__file__).resolve().parents[3]
CSRC = ROOT / "csrc"
BUILD = ROOT / "build"


def cdef_from_header(text: str) -> str:
    """Turn satexp.h into a cffi cdef: drop preprocessor lines, inline integer macros."""
    macros = dict(re.findall(r"^#define\s+(SX_[A-Z_]+)\s+(\d+)", text, flags=re.MULTILINE))
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.DOTALL)
    text = re.sub(r"//[^\n]*", "", text)
    lines = [ln for ln in text.splitlines() if not ln.lstrip().startswith("#")]
    body = "\n".join(lines).replace('extern "C" {', "")
    # drop the closing brace of the extern "C" block (a lone "}" line)
    body = "\n".join(ln for ln in body.splitlines() if ln.strip() != "}")
    for k, v in macros.items():
        body = re.sub(rf"\b{k}\b", v, body)
    return body


def build() -> Path:
    """Compile the extension and copy it into the package root (``src/satexp/``); return its path."""
    header = (CSRC / "satexp.h").read_text()
    ffi = FFI()
    ffi.cdef(cdef_from_header(header))
    cflags = shlex.split(os.environ.get("SATEXP_CFLAGS", "-std=c99 -O2"))
    # cffi's generated glue is not pedantic-clean C99; the core itself is
    # compiled with the full -Werror set by the Makefile.
    glue_flags = [f for f in cflags if f not in ("-Wpedantic", "-std=c99", "-Werror")]
    glue_flags += ["-Wno-unused-parameter"]
    ldflags = shlex.split(os.environ.get("SATEXP_LDFLAGS", ""))
    ffi.set_source(
        "satexp._sx",
        '#include "satexp.h"',
        include_dirs=[str(CSRC)],
        extra_objects=[str(BUILD / "libsatexp.a")],
        extra_compile_args=glue_flags,
        extra_link_args=ldflags,
        libraries=["m"],
    )
    tmp = BUILD / "cffi"
    tmp.mkdir(parents=True, exist_ok=True)
    so = Path(ffi.compile(tmpdir=str(tmp), verbose=False))
    dest = Path(__file__).resolve().parents[1] / so.name
    tmp_dest = dest.with_name(dest.name + ".tmp")
    shutil.copy2(so, tmp_dest)
    os.replace(tmp_dest, dest)  # atomic: a process that has the old .so mapped keeps it intact
    return dest


if __name__ == "__main__":
    out = build()
    print(f"built {out.relative_to(ROOT)}", file=sys.stderr)
