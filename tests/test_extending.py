"""docs/extending.md's promise, proved in a scratch copy of the tree.

A new actuator (a quantizer, tau = q round(u/q)) touches 3 C files + 1 Python
module + its shipped spec case; a new plant (a toy with 3 states) 3 C files +
1 Python module + its spec.  Nothing else: no test, no table, no signal code.
The copy is built once (the core compiled once, ``make binding``), the C
driver runs over every kind it finds, and the suite's own coverage, book and
C-against-reference tests run there unchanged, byte for byte.  The toy files
are in tests/extending/.

Slow (one C build, about 30 s) but not skipped: CI runs it.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOYS = ROOT / "tests" / "extending"
ACTUATOR_FILES = {"csrc/satexp.h", "csrc/sx_actuator.c", "csrc/sx_blocks.c",
                  "src/satexp/blocks/actuator_quantizer.py", "experiments/actuators.toml"}
PLANT_FILES = {"csrc/satexp.h", "csrc/sx_plant_toy.c", "csrc/sx_blocks.c",
               "src/satexp/blocks/plant_toy.py", "experiments/toy.toml"}

pytestmark = pytest.mark.slow


def _copy_tree(dest: Path) -> None:
    """The files a fresh clone would have (tracked + untracked-not-ignored), without build outputs."""
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, check=True,
                         capture_output=True).stdout
    for f in (f for f in out.decode().split("\0") if f):
        src = ROOT / f
        if src.is_file() and not f.endswith((".so", ".o")):
            (dest / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / f)


class Tree:
    """A scratch copy and the files changed in it."""

    def __init__(self, root: Path) -> None:
        self.root, self.touched = root, {"actuator": set(), "plant": set()}

    def edit(self, kind: str, rel: str, old: str, new: str) -> None:
        path = self.root / rel
        text = path.read_text()
        assert text.count(old) == 1, f"{rel}: anchor {old!r} found {text.count(old)} times"
        path.write_text(text.replace(old, new))
        self.touched[kind].add(rel)

    def add(self, kind: str, rel: str, text: str, append: bool = False) -> None:
        path = self.root / rel
        assert append == path.exists(), rel
        path.write_text((path.read_text() if append else "") + text)
        self.touched[kind].add(rel)


def _add_quantizer(t: Tree) -> None:
    """The actuator of docs/extending.md: enum value and field, its ops, one case; one Python module; one case."""
    t.edit("actuator", "csrc/satexp.h", "    SX_ACT_LOCK_IN_PLACE = 5",
           "    SX_ACT_QUANTIZER = 6, /* toy: tau = q round(u/q) (docs/extending.md) */\n    SX_ACT_LOCK_IN_PLACE = 5")
    t.edit("actuator", "csrc/satexp.h", "    double t_fail;   /* lock-in-place failure time t_f [s] */\n",
           "    double t_fail;   /* lock-in-place failure time t_f [s] */\n    double quantum;  /* toy quantizer step q > 0 */\n")
    part = (TOYS / "sx_actuator_quantizer.c.part").read_text()
    t.edit("actuator", "csrc/sx_actuator.c", "/* ------------------------------------------------- the block on its own */",
           part.strip() + "\n\n/* ------------------------------------------------- the block on its own */")
    t.edit("actuator", "csrc/sx_blocks.c", "extern const sx_actuator_ops sx_actuator_lock_ops;",
           "extern const sx_actuator_ops sx_actuator_quantizer_ops;\nextern const sx_actuator_ops sx_actuator_lock_ops;")
    t.edit("actuator", "csrc/sx_blocks.c", "    case SX_ACT_LOCK_IN_PLACE:",
           "    case SX_ACT_QUANTIZER: return &sx_actuator_quantizer_ops;\n    case SX_ACT_LOCK_IN_PLACE:")
    t.add("actuator", "src/satexp/blocks/actuator_quantizer.py", (TOYS / "toy_actuator.py").read_text())
    t.add("actuator", "experiments/actuators.toml", (TOYS / "actuators_case.toml").read_text(), append=True)


def _add_toy_plant(t: Tree) -> None:
    """The plant of docs/extending.md: enum value, params struct and field, its ops file, one case; one module; one spec."""
    t.edit("plant", "csrc/satexp.h", "    SX_PLANT_FLEXIBLE_ARM = 4",
           "    SX_PLANT_TOY = 5, /* toy 3-state plant (docs/extending.md) */\n    SX_PLANT_FLEXIBLE_ARM = 4")
    t.edit("plant", "csrc/satexp.h", "typedef struct sx_actuator_params {",
           "typedef struct sx_toy_params { double a, b, z0; } sx_toy_params;\n\ntypedef struct sx_actuator_params {")
    t.edit("plant", "csrc/satexp.h", "    sx_flexible_arm_params flexible_arm;\n",
           "    sx_flexible_arm_params flexible_arm;\n    sx_toy_params toy;\n")
    t.add("plant", "csrc/sx_plant_toy.c", (TOYS / "sx_plant_toy.c").read_text())
    t.edit("plant", "csrc/sx_blocks.c", "extern const sx_plant_ops sx_plant_flexible_arm_ops;",
           "extern const sx_plant_ops sx_plant_toy_ops;\nextern const sx_plant_ops sx_plant_flexible_arm_ops;")
    t.edit("plant", "csrc/sx_blocks.c", "    case SX_PLANT_FLEXIBLE_ARM:",
           "    case SX_PLANT_TOY: return &sx_plant_toy_ops;\n    case SX_PLANT_FLEXIBLE_ARM:")
    t.add("plant", "src/satexp/blocks/plant_toy.py", (TOYS / "toy_plant.py").read_text())
    t.add("plant", "experiments/toy.toml", (TOYS / "toy.toml").read_text())


def _run(argv: list[str], cwd: Path, timeout: float = 600) -> str:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "SATEXP_EXPERIMENTS", "SATEXP_RUNS_DIR")}
    env.update(PYTHONPATH=str(cwd / "src"), SATEXP_TEST_SHORT="1")
    r = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False)
    assert r.returncode == 0, f"{' '.join(argv)} failed ({r.returncode}):\n{r.stdout[-4000:]}\n{r.stderr[-4000:]}"
    return r.stdout


@pytest.fixture(scope="module")
def tree(tmp_path_factory: pytest.TempPathFactory) -> Tree:
    """The scratch copy with both toys added, built once (the core once, one binding, the driver)."""
    root = tmp_path_factory.mktemp("extending") / "tree"
    _copy_tree(root)
    t = Tree(root)
    _add_quantizer(t)
    _add_toy_plant(t)
    _run(["make", "-s", "binding", "build/sx_driver", f"PYTHON={sys.executable}"], root)
    return t


def test_a_new_kind_touches_three_c_files_and_one_python_module(tree: Tree) -> None:
    assert tree.touched["actuator"] == ACTUATOR_FILES
    assert tree.touched["plant"] == PLANT_FILES
    for kind, files in tree.touched.items():
        c = {f for f in files if f.startswith("csrc/")}
        py = {f for f in files if f.endswith(".py")}
        assert len(c) == 3 and len(py) == 1, (kind, files)
        assert not any(f.startswith("tests/") for f in files)
    assert len(list(tree.root.glob("src/satexp/_sx*.so"))) == 1  # one build path, one extension module


def test_the_c_driver_finds_the_new_kinds(tree: Tree) -> None:
    out = _run([str(tree.root / "build" / "sx_driver")], tree.root)
    assert "actuator quantizer" in out and "plant 5 nn 1" in out, out[-2000:]
    assert out.rstrip().endswith("0 failed")


def test_the_suites_own_tests_pass_unedited(tree: Tree) -> None:
    """Coverage, book and C-against-reference tests of the copy, byte for byte, with no hand edit."""
    out = _run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "no:randomly",
                "tests/test_book_numbers.py", "tests/test_spec.py::test_every_parameter_cites_its_source",
                "tests/test_core_vs_reference.py", "-k", "covers or covered or quant or toy or cites"], tree.root)
    m = re.search(r"(\d+) passed", out)
    assert m and int(m.group(1)) >= 10 and "failed" not in out, out[-2000:]


PROBE = r'''
import math, sys
import numpy as np
from satexp.blocks import ACTUATORS, PLANTS
from satexp.core.params import Params
from satexp.core.signals import catalogue
from satexp.core.weights import weights_for
from satexp.engines import simulate
from satexp.engines.cbinding import ffi, lib, _fill_struct
from satexp.experiments import load_experiment

# the quantizer alone: C against its Python module on halves and small negatives, bytes compared
q = ACTUATORS["quantizer"]
a = Params().actuator
a.kind, a.quantum = "quantizer", 0.25
ca = ffi.new("sx_actuator_params *")
_fill_struct(ca[0], a, ffi.typeof("sx_actuator_params"), "actuator")
us = [k * 0.125 for k in range(-48, 49)] + [-1e-9, -0.1, 0.1, -0.0, 0.0, 0.37, -0.37, 7.0, -7.0]
out = ffi.new("double *")
c = []
for u in us:
    assert lib.sx_actuator_output(ca, ffi.NULL, 0.0, u, out) == 0
    c.append(out[0])
py = [q.output(a, [], 0.0, u) for u in us]
assert np.array(c).tobytes() == np.array(py).tobytes(), "C vs reference quantizer"
even = [max(min(0.25 * round(u / 0.25), 5.0), -5.0) for u in us]  # Python's round: half to even
assert any(x != y for x, y in zip(even, c)), "half-to-even differs from C at the halves"
as_int = [max(min(0.25 * int(q.c_round(u / 0.25)), 5.0), -5.0) for u in us]  # through an int: -0.0 lost
np.testing.assert_array_equal(np.array(as_int), np.array(c))  # assert_array_equal cannot tell them apart...
assert np.array(as_int).tobytes() != np.array(c).tobytes()  # ...the bytes can
assert any(math.copysign(1.0, v) < 0 and v == 0 for v in c), "C gives -0.0"

# the toy plant: its three states are signals with no edit to the signal code
p = load_experiment("toy").resolve()["nn"]
names = [i.name for i in catalogue(p)]
assert "z" in names and p.nx == 3
w = weights_for(p, 0)
rc, rp = simulate(p, w, "c"), simulate(p, w, "python")
for k in rc.signals:
    assert rc.signals[k].tobytes() == rp.signals[k].tobytes(), k
states = np.column_stack([rc.signals["x"], rc.signals["z"]])
assert states.shape[1] == 3 and np.ptp(rc.signals["z"]) > 0.05
print("probe ok", len(us), names[-1])
'''


def test_the_quantizer_and_the_toy_plant_byte_for_byte(tree: Tree) -> None:
    out = _run([sys.executable, "-c", PROBE], tree.root)
    assert "probe ok" in out
