"""Shared fixtures and helpers for the satexp test suite."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "src") not in sys.path:  # a checkout without `pip install -e .`
    sys.path.insert(0, str(ROOT / "src"))

from satexp import engines  # noqa: E402
from satexp.core.result import SimResult  # noqa: E402

# Under valgrind or the sanitizers the suite runs on shorter horizons (set by
# the Makefile targets); the C driver csrc/tests/sx_driver.c covers full ones.
SHORT = os.environ.get("SATEXP_TEST_SHORT") == "1"

# `make sanitize` preloads the ASan runtime, which refuses CasADi's dlopen of its IPOPT plugin
# (RTLD_DEEPBIND, google/sanitizers#611): what loads IPOPT (the floor, a verdicts row's floor, the
# README's `satexp floor` / `satexp report`) is third-party code there and is left out -- there and only
# there; `make test` runs it.  The CasADi models (tests/test_optimize_models.py) still run under the sanitizers.
UNDER_ASAN = "libasan" in os.environ.get("LD_PRELOAD", "")
needs_ipopt = pytest.mark.skipif(UNDER_ASAN, reason="IPOPT cannot be loaded under the ASan runtime (RTLD_DEEPBIND)")
"""Mark (``pytestmark = needs_ipopt``) of a test that loads CasADi's IPOPT plugin: skipped under ASan."""


def horizon(full: float) -> float:
    """The horizon a test uses: ``full``, or 0.5 s in short mode."""
    return 0.5 if SHORT else full


def require_core() -> None:
    """Fail (not skip) when the C binding has not been built."""
    if not engines.available():
        pytest.fail("the C core is not built: run `make` first")


def assert_signals_close(a: SimResult, b: SimResult, tol: float = 1e-9) -> None:
    """Every signal of ``a`` and ``b`` agrees within ``tol``, absolute or relative
    to the signal's largest magnitude.  A failure names the signal, the time and both values."""
    assert a.status == b.status, f"status differs: {a.status!r} vs {b.status!r} ({a.message} | {b.message})"
    assert a.n == b.n, f"sample counts differ: {a.n} vs {b.n}"
    np.testing.assert_array_equal(a.t, b.t)
    assert set(a.signals) == set(b.signals)
    for name in sorted(a.signals):
        x, y = a.signals[name], b.signals[name]
        if tol == 0.0 and x.shape == y.shape and x.tobytes() != y.tobytes():  # bit for bit (sign of 0, NaN)
            xr, yr = x.reshape(x.shape[0], -1), y.reshape(y.shape[0], -1)
            k, j = np.argwhere(xr.view(np.uint64) != yr.view(np.uint64))[0]
            pytest.fail(f"signal {name}[{j}] differs in its bits at t = {a.t[k]:.4f} s: "
                        f"{a.engine} = {xr[k, j]!r}, {b.engine} = {yr[k, j]!r}")
        assert x.shape == y.shape, f"{name}: shapes {x.shape} vs {y.shape}"
        scale = max(float(np.max(np.abs(x))) if x.size else 0.0, 1.0)
        err = np.abs(x - y).reshape(x.shape[0], -1)
        bad = err > tol * scale
        if bad.any():
            k, j = np.argwhere(bad)[0]
            xv, yv = x.reshape(x.shape[0], -1)[k, j], y.reshape(y.shape[0], -1)[k, j]
            pytest.fail(
                f"signal {name}[{j}] differs at t = {a.t[k]:.4f} s: {a.engine} = {xv!r}, "
                f"{b.engine} = {yv!r} (|diff| = {abs(xv - yv):.3e} > {tol:g} x {scale:.3g})"
            )


def fresh_signals() -> None:
    """``preexec_fn`` of a child that a test interrupts: SIGINT and SIGTERM at their defaults, unblocked.

    A child inherits its parent's ignored and blocked signals across exec, and Python installs its
    KeyboardInterrupt handler only where SIGINT is not ignored at start-up; a pytest worker that earlier
    ran something leaving SIGINT ignored or blocked would otherwise start a satexp that never sees the
    test's Ctrl-C (the sweep then completes, rc 0). A user's shell starts satexp with the defaults.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
