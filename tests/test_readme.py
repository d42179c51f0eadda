"""The README as a newcomer reads it (issue 18, item 7): every command and snippet, in order, on a fresh runs dir.

The code is taken from README.md when the test runs -- fenced blocks (```` ``` ````, ```` ```python ````), indented
blocks, and the inline `` `satexp ...` `` commands of the prose -- so a later edit of the README is covered
without touching this file.  Each shell line runs in bash in a fresh directory (``./runs`` is the runs dir), with
``satexp`` on the PATH pointing at this checkout; each Python block runs as a script there.

What is not run, and why (an explicit list: a new command the list does not name is run):

* ``make`` and ``make test`` -- the build this test runs in, and the suite it is part of;
* the ```` ```c ```` block -- a fragment with ``...`` placeholders; the complete program is
  ``csrc/tests/sx_driver.c`` (run by ``make sanitize`` / ``make valgrind``).

Placeholders are filled in: ``RUN1 RUN2`` / ``RUN_A RUN_B`` with the two latest runs of one experiment, ``EXP``
with ``pendulum``.  ``satexp claims flexible`` writes into a copy of docs/fidelity.md (``--doc``), never into the
checkout.  ``satexp view`` runs headless (no ``$DISPLAY``): exit 1 with the ``--web``/``--save`` hint.  ``--spawn``
starts the real viewer binary (on a free port, ``$SATEXP_VIEWER_PORT``): its listening socket must be on
127.0.0.1 only, and it is stopped afterwards.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from conftest import UNDER_ASAN, require_core

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
NOT_RUN = {"make": "the build this test runs in", "make test": "the test suite this test is part of"}
NEEDS_IPOPT = ("satexp floor", "satexp report")
"""Commands that load CasADi's IPOPT plugin (the floor, and the report's floor column): under the ASan runtime of
``make sanitize`` that plugin cannot be loaded (RTLD_DEEPBIND, google/sanitizers#611), so there -- and only there --
they are left out (``conftest.UNDER_ASAN``), as tests/test_floor.py is; ``make test`` runs them."""


@dataclass
class Snippet:
    lang: str  # "sh", "python", "c"
    code: str
    line: int  # in README.md


def snippets(text: str) -> list[Snippet]:
    """Fenced blocks, indented blocks and inline `satexp ...` spans (of whole paragraphs), in reading order."""
    out: list[Snippet] = []
    lines = text.splitlines()
    para: list[tuple[int, str]] = []

    def flush() -> None:
        if para:
            joined = " ".join(x for _, x in para)
            for span in re.findall(r"`(satexp [^`]+)`", joined):
                out.append(Snippet("inline", " ".join(span.split()), para[0][0]))
            para.clear()

    i = 0
    while i < len(lines):
        m = re.match(r"^```(\w*)\s*$", lines[i])
        if m:
            flush()
            lang = m.group(1) or "sh"
            j = i + 1
            while not lines[j].startswith("```"):
                j += 1
            out.append(Snippet(lang, "\n".join(lines[i + 1:j]), i + 1))
            i = j + 1
            continue
        if lines[i].startswith("    ") and (i == 0 or not lines[i - 1].strip()) and lines[i].strip():
            flush()
            j = i
            while j < len(lines) and (lines[j].startswith("    ") or not lines[j].strip()):
                j += 1
            out.append(Snippet("sh", "\n".join(x[4:] for x in lines[i:j] if x.strip()), i + 1))
            i = j
            continue
        if lines[i].strip():
            para.append((i + 1, lines[i]))
        else:
            flush()
        i += 1
    flush()
    return out


def commands(sn: Snippet) -> list[str]:
    """The shell commands of a block: one per line (``a && b`` split, comments kept for bash to drop); an inline
    synopsis ``satexp registry check|rebuild`` is each of its alternatives."""
    cmds = []
    for line in sn.code.splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        for c in line.split("&&"):
            c = c.strip()
            alt = re.search(r"\b(\w+(?:\|\w+)+)\b", c) if sn.lang == "inline" else None
            if alt:
                cmds += [c[:alt.start()] + a + c[alt.end():] for a in alt.group(1).split("|")]
            else:
                cmds.append(c)
    return cmds


def test_the_snippets_are_found() -> None:
    """The parser sees the README's blocks (so the test below cannot pass by finding nothing)."""
    sn = snippets(README.read_text(encoding="utf-8"))
    langs = [s.lang for s in sn]
    assert langs.count("python") >= 1 and langs.count("c") >= 1 and langs.count("inline") >= 2
    cmds = [c for s in sn if s.lang in ("sh", "inline") for c in commands(s)]
    assert sum(c.startswith("satexp ") for c in cmds) >= 15
    assert any("--spawn" in c for c in cmds) and any(c.startswith("satexp view") for c in cmds)
    assert {c.split("#")[0].strip() for c in cmds if c.startswith("make")} == set(NOT_RUN)


def _listeners(port: int) -> list[str]:
    out = []
    for f in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(f).read_text().splitlines()[1:]:
            cols = line.split()
            addr, p = cols[1].split(":")
            if int(p, 16) == port and cols[3] == "0A":
                out.append(addr)
    return out


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _latest_two(runs: Path, experiment: str | None = None) -> list[str]:
    with sqlite3.connect(runs / "registry.sqlite") as c:
        if experiment is None:  # the experiment of the latest run
            experiment = c.execute("select experiment from runs where sweep_id is null "
                                   "order by started desc limit 1").fetchone()[0]
        ids = [r[0] for r in c.execute("select run_id from runs where experiment = ? and sweep_id is null "
                                       "order by started desc limit 2", (experiment,))]
    assert len(ids) == 2, ids
    return ids[::-1]


def test_every_readme_command_and_snippet_in_order(tmp_path: Path) -> None:
    require_core()
    work = tmp_path / "newcomer"
    work.mkdir()
    bindir = tmp_path / "bin"
    bindir.mkdir()
    shim = bindir / "satexp"
    shim.write_text(f"#!/bin/sh\nexec {sys.executable} -m satexp.cli \"$@\"\n")
    shim.chmod(0o755)
    doc = tmp_path / "fidelity.md"
    shutil.copy(ROOT / "docs" / "fidelity.md", doc)
    viewer_port = _free_port()
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET", "SATEXP_RUNS_DIR", "SATEXP_EXPERIMENTS")}
    env.update(PATH=f"{bindir}{os.pathsep}{env.get('PATH', '')}", PYTHONPATH=str(ROOT / "src"),
               SATEXP_VIEWER_PORT=str(viewer_port), RERUN_ANALYTICS="off")
    runs = work / "runs"
    viewers: list[int] = []
    ran: list[str] = []
    try:
        for sn in snippets(README.read_text(encoding="utf-8")):
            where = f"README.md:{sn.line}"
            if sn.lang == "c":
                continue  # a fragment (see the module docstring)
            if sn.lang == "python":
                r = subprocess.run([sys.executable, "-c", sn.code], cwd=work, env=env, capture_output=True,
                                   text=True, timeout=300)
                assert r.returncode == 0, (where, r.stderr)
                ran.append("python block")
                continue
            for cmd in commands(sn):
                bare = cmd.split("#")[0].strip()
                if bare in NOT_RUN:
                    continue
                if UNDER_ASAN and bare.startswith(NEEDS_IPOPT):
                    continue
                if not bare.startswith("satexp "):
                    pytest.fail(f"{where}: a command this test does not know how to run: {cmd!r}")
                if re.search(r"\bRUN1 RUN2\b|\bRUN_A RUN_B\b", bare):
                    a, b = _latest_two(runs)
                    bare = re.sub(r"\bRUN1 RUN2\b|\bRUN_A RUN_B\b", f"{a} {b}", bare)
                bare = re.sub(r"\bEXP\b", "pendulum", bare)
                if bare.startswith("satexp claims"):
                    bare += f" --doc {doc}"
                t0 = time.perf_counter()
                r = subprocess.run(["bash", "-c", bare], cwd=work, env=env, capture_output=True, text=True,
                                   timeout=600)
                print(f"{time.perf_counter() - t0:6.1f} s  {bare}")  # shown with -s: where the time goes
                ran.append(bare)
                viewers += [int(p) for p in re.findall(r"\(pid (\d+)\)", r.stderr)]
                assert "Traceback" not in r.stderr, (where, bare, r.stderr)
                if bare.startswith("satexp view") and "--save" not in bare and "--web" not in bare:
                    # headless: not a usage error, one line, the way out named
                    assert r.returncode == 1, (where, bare, r.returncode, r.stderr)
                    assert r.stderr.count("\n") == 1 and "--web" in r.stderr and "--save" in r.stderr, r.stderr
                    continue
                assert r.returncode == 0, (where, bare, r.returncode, r.stdout[-2000:], r.stderr[-2000:])
                if "--spawn" in bare:
                    assert viewers, ("--spawn started no viewer", r.stderr)
                    addrs = _listeners(viewer_port)
                    assert addrs and set(addrs) == {"0100007F"}, addrs  # 127.0.0.1 only
                    assert Path(f"/proc/{viewers[-1]}/exe").resolve().name == "rerun"
    finally:
        for pid in viewers:
            try:
                os.kill(pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        time.sleep(0.2)
    # the README was run, not skimmed: the runs it promises exist
    assert sum(x.startswith("satexp ") for x in ran) >= 15 and "python block" in ran
    with sqlite3.connect(runs / "registry.sqlite") as c:
        exps = {r[0] for r in c.execute("select distinct experiment from runs")}
        assert {"flexible_sine", "pendulum", "twolink"} <= exps
        assert c.execute("select count(*) from runs where status = 'ok' and sweep_id is not null").fetchone()[0] > 0
    assert (work / "runs").is_dir() and not (work / "docs").exists()
