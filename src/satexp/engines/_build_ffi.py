"""cffi build script (API mode) for the C core -> extension ``satexp._sx``.

Layer 1 of 3 (argon2-cffi style): this script; layer 2 is the generated
``satexp._sx`` module; layer 3 is the small Pythonic API in
:mod:`satexp.engines.cbinding`.  The declarations are taken from
``csrc/satexp.h`` itself so the binding never drifts from the header, and the
C sources ``csrc/sx_*.c`` are compiled straight into the extension (no
``build/libsatexp.a``).  Two ways in:

* the build backend: ``setup.py`` names ``src/satexp/engines/_build_ffi.py:ffi``
  in ``cffi_modules``, so ``pip install .``, ``pip wheel .`` and
  ``python -m build`` compile the core with no ``make``;
* ``make binding`` runs this file as a script (through the shim
  ``src/satexp/_build_ffi.py``): :func:`build` compiles the same ``ffi`` and
  copies the extension into ``src/satexp/`` (removing any other build of
  ``satexp._sx`` there, so the tree holds one extension module).

One compilation of the core: with ``$SATEXP_CORE_LIB`` set (``make binding``
passes ``build/libsatexp.a``, the core compiled once with the full -Werror
set) the extension links that library and compiles only cffi's glue; without
it (the build backend, ``pip install .``) the sources are compiled here.

Compiler flags: ``$SATEXP_CFLAGS`` (the Makefile passes its full
``-std=c99 -Wall ... -ffp-contract=off`` set), default :data:`CORE_FLAGS`.
``-ffp-contract=off`` is always added: without it the compiler may fuse
``a*b + c`` into an FMA and the C core would no longer agree bit for bit
with the numpy reference.  ``$SATEXP_LDFLAGS`` adds link flags (sanitizers).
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

CORE_FLAGS = ("-std=c99", "-O2", "-ffp-contract=off")
"""Default compiler flags of the core (and of the cffi glue, which is compiled with it)."""

# cffi's generated glue is not pedantic-clean C99, and it is compiled in the
# same command as the core sources: warnings as errors stay a Makefile matter
# (`make lib` compiles the core alone with the full -Werror set).
_GLUE_UNSAFE = ("-Wpedantic", "-pedantic", "-Werror")


def cdef_from_header(text: str) -> str:
    """Turn satexp.h into a cffi cdef: drop preprocessor lines, inline integer macros.

    Parameters
    ----------
    text : str
        The header's text.

    Returns
    -------
    str
        Declarations cffi can parse.
    """
    macros = dict(re.findall(r"^#define\s+(SX_[A-Z_]+)\s+(\d+)", text, flags=re.MULTILINE))
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.DOTALL)
    text = re.sub(r"//[^\n]*", "", text)
    lines = [ln for ln in text.splitlines() if not ln.lstrip().startswith("#")]
    body = "\n".join(lines).replace('extern "C" {', "")
    # drop the closing brace of the extern "C" block (a lone "}" line)
    body = "\n".join(ln for ln in body.splitlines() if ln.strip() != "}")
    for k, v in macros.items():
        body = re.sub(rf"\b{k}\b", v, body)
    # and the integer macros themselves, as constants of the module (lib.SX_MAX_SIGNALS)
    return body + "\n" + "".join(f"#define {k} {v}\n" for k, v in macros.items())


def compile_flags() -> list[str]:
    """Compiler flags of the extension: ``$SATEXP_CFLAGS`` (or :data:`CORE_FLAGS`), FP-exact.

    Returns
    -------
    list of str
    """
    flags = shlex.split(os.environ.get("SATEXP_CFLAGS", "")) or list(CORE_FLAGS)
    flags = [f for f in flags if f not in _GLUE_UNSAFE]
    if "-ffp-contract=off" not in flags:
        flags.append("-ffp-contract=off")
    return flags + ["-Wno-unused-parameter"]


def make_ffi(relative: bool = True) -> FFI:
    """The :class:`cffi.FFI` of ``satexp._sx``: header declarations, C sources, flags.

    Parameters
    ----------
    relative : bool
        Paths relative to the working directory (what setuptools wants; the
        build backend runs in the project root), else absolute (for
        :meth:`cffi.FFI.compile`, which compiles inside its temporary directory).

    Returns
    -------
    cffi.FFI

    Raises
    ------
    FileNotFoundError
        If ``csrc/`` (header or sources) is missing, e.g. an sdist built without it.
    """
    header = CSRC / "satexp.h"
    sources = sorted(CSRC.glob("sx_*.c"))
    if not header.is_file() or not sources:
        raise FileNotFoundError(f"C sources of the core not found in {CSRC} (satexp.h, sx_*.c)")
    def _rel(p: Path) -> str:
        if not relative:
            return str(p)
        try:
            return os.path.relpath(p)
        except ValueError:  # another drive (Windows)
            return str(p)

    lib = os.environ.get("SATEXP_CORE_LIB", "")
    objects: list[str] = []
    if lib:
        if not Path(lib).is_file():
            raise FileNotFoundError(f"$SATEXP_CORE_LIB={lib}: no such library (run `make lib`)")
        objects, sources = [str(Path(lib).resolve())], []
    out = FFI()
    out.cdef(cdef_from_header(header.read_text(encoding="utf-8")))
    out.set_source(
        "satexp._sx",
        '#include "satexp.h"',
        sources=[_rel(s) for s in sources],
        extra_objects=objects,
        include_dirs=[_rel(CSRC)],
        extra_compile_args=compile_flags(),
        extra_link_args=shlex.split(os.environ.get("SATEXP_LDFLAGS", "")),
        libraries=["m"],
        depends=[_rel(header), _rel(CSRC / "sx_internal.h")] + objects,  # a new library relinks
    )
    return out


ffi = make_ffi()
"""Module-level FFI object, the entry point named in setup.py's ``cffi_modules``."""


def build() -> Path:
    """Compile the extension and copy it into the package root (``src/satexp/``).

    Returns
    -------
    Path
        The installed extension file.
    """
    tmp = BUILD / "cffi"
    tmp.mkdir(parents=True, exist_ok=True)
    so = Path(make_ffi(relative=False).compile(tmpdir=str(tmp), verbose=False))
    dest = Path(__file__).resolve().parents[1] / so.name
    tmp_dest = dest.with_name(dest.name + ".tmp")
    shutil.copy2(so, tmp_dest)
    os.replace(tmp_dest, dest)  # atomic: a process that has the old .so mapped keeps it intact
    for other in dest.parent.glob("_sx.*"):  # one extension module in the tree (no stale abi3 build beside it)
        if other != dest and other.suffix in (".so", ".pyd"):
            other.unlink()
    return dest


if __name__ == "__main__":
    out = build()
    print(f"built {out.relative_to(ROOT)}", file=sys.stderr)
