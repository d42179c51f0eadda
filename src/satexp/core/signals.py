"""The signals of one run: names, shapes, component labels, units, block.

This catalogue is the single description of what the engines write and what
the recorder, the signals file and the metrics read.  Each signal belongs to a
block of the diagram (Figs. 3.1, 4.1, 6.2), which is also its entity path in
the Rerun recording: ``/<case>/<block>/<name>``.

It is the Python half of the C core's signal-descriptor table (``sx_signal_desc``:
``base_signals`` in ``sx_sim.c``, ``sx_fast_signals`` in ``sx_fast.c``, and the
``signals`` of a law's or a plant's ops), in the same order: the signals every
configuration writes, the law's own (:data:`satexp.blocks.LAWS`, ``SIGNALS``),
the fast loop's where the plant has a fast subsystem, and the plant's own
(:data:`satexp.blocks.PLANTS`, ``SIGNALS``: states beyond ``[q, q']``), then the sensor's
(``y``, where a sensor kind other than ``none`` is on).  The
names and widths are checked against ``sx_signal_table`` for every plant at
import of :mod:`satexp.engines.cbinding`; the reference engine writes every
signal of this catalogue.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .. import blocks

if TYPE_CHECKING:  # only for the annotations: this module is below satexp.core.params
    from .params import Params


@dataclass(frozen=True)
class SignalInfo:
    """One signal column.

    Attributes
    ----------
    name : str
        Key in :attr:`~satexp.core.result.SimResult.signals` and in the ``.npz`` file.
    block : str
        Block of the diagram: reference, plant, tracking, controller, actuator,
        nn, fast, fast_nn.
    entity : str
        Entity name inside the block (Rerun path ``/<case>/<block>/<entity>``).
    labels : tuple of str
        Component names (one per column).
    unit : str
        Physical unit of every component.
    doc : str
        What it is, with its equation.
    """

    name: str
    block: str
    entity: str
    labels: tuple[str, ...]
    unit: str
    doc: str

    @property
    def width(self) -> int:
        """Number of columns."""
        return len(self.labels)


def _state_labels(nj: int, prefix: str) -> tuple[str, ...]:
    if nj == 1:
        return (f"{prefix}1", f"{prefix}2")
    return (f"{prefix}1", f"{prefix}2", f"{prefix}1_dot", f"{prefix}2_dot")


def catalogue(p: Params) -> list[SignalInfo]:
    """Every signal of a run of ``p``, in engine order.

    Parameters
    ----------
    p : Params

    Returns
    -------
    list of SignalInfo
    """
    sensor = getattr(getattr(p, "sensor", None), "kind", "none")
    return list(_catalogue(p.plant, p.controller.law, int(p.nn.n_hidden), int(p.nnf.n_hidden), str(sensor)))


@functools.lru_cache(maxsize=256)
def _catalogue(plant: str, law_name: str, n_hidden: int, nf_hidden: int,
               sensor: str = "none") -> tuple[SignalInfo, ...]:
    """The catalogue of a configuration: it depends on the plant, the law, the two NN sizes and the sensor only."""
    pt = blocks.PLANTS[plant].TABLE
    nj, nfast = pt.NJ, pt.NFAST
    j = tuple(str(i + 1) for i in range(nj))
    xu, tu = "rad, rad/s", "N·m"  # every plant of the text is rotational
    out = [
        SignalInfo("xd", "reference", "xd", _state_labels(nj, "xd"), xu, "desired state x_d (3.2) / [q_d, q_d']"),
        SignalInfo("x", "plant", "x", _state_labels(nj, "x"), xu, "plant state x (3.1) / [q, q'] (4.29)"),
        SignalInfo("e", "tracking", "e", _state_labels(nj, "e"), xu,
                   "tracking error: e = x - x_d (3.3) for Brunovsky, e = q_d - q (4.2)/(6.12)"),
        SignalInfo("r", "tracking", "r", tuple(f"r{i}" for i in j), "rad/s", "filtered error (3.4)/(4.3)/(6.13)"),
        SignalInfo("w", "controller", "w", tuple(f"w{i}" for i in j), tu, "tracking law (3.9)/(4.7)/(6.16)"),
        SignalInfo("v", "controller", "v", tuple(f"v{i}" for i in j), tu, "robust term (3.17)/(4.14)/(6.22)"),
        SignalInfo("u", "controller", "u", tuple(f"u{i}" for i in j), tu, "command u = w - NN (3.11)/(4.10)/(6.19)"),
        SignalInfo("tau", "actuator", "tau", tuple(f"tau{i}" for i in j), tu, "actuator output tau = sat(u) (1.1)"),
        SignalInfo("delta", "actuator", "delta", tuple(f"delta{i}" for i in j), tu, "delta = tau - u (1.2)"),
        SignalInfo("tau_needed", "reference", "tau_needed", tuple(f"tau_needed{i}" for i in j), tu,
                   "torque the reference needs: the plant's inverse dynamics along x_d, with the known disturbance"),
        SignalInfo("nn_out", "nn", "output", tuple(f"nn{i}" for i in j), tu, "NN output W^T sigma (3.13)/(4.11)/(6.20)"),
        SignalInfo("nn_wnorm", "nn", "weight_norm", ("||W||_F",), "1", "Frobenius norm of W (2.2)"),
        SignalInfo("nn_W", "nn", "weights", tuple(f"W[{i},{k}]" for i in range(n_hidden + 1) for k in range(nj)),
                   "1", "second-layer weights W, row-major [(L+1) x nj]"),
    ]
    law = blocks.LAWS.get(law_name)
    for sig in (law.SIGNALS if law is not None else ()):
        out.append(SignalInfo(sig.name, sig.block, sig.name, sig.component_labels(nj), sig.unit, sig.doc))
    if nfast:
        nwf = nf_hidden + 1
        z = ("zeta1_1", "zeta1_2", "zeta2_1", "zeta2_2")
        out += [
            SignalInfo("zeta", "fast", "zeta", z, "1", "fast state zeta = [zeta1, zeta2] (6.7)"),
            SignalInfo("zeta_hat", "fast", "zeta_hat", tuple(s + "_hat" for s in z), "1",
                       "estimator state (fast.estimator: stable, from (6.31)-(6.32), or Appendix A xFE)"),
            SignalInfo("zeta_tilde", "fast", "zeta_tilde", tuple(s + "_tilde" for s in z), "1",
                       "zeta - zeta_hat (NN_F input, Sec. 6.5)"),
            SignalInfo("xi_bar", "fast", "xi_bar", ("xi_bar1", "xi_bar2"), "1", "quasi-steady state zeta_bar (Sec. 6.2)"),
            SignalInfo("qf", "fast", "qf", ("qf1", "qf2"), "1",
                       "flexible modes q_f: eps^2 (zeta1 + zeta_bar) (6.9) on the reduced model, the state on the arm"),
            SignalInfo("qf_dot", "fast", "qf_dot", ("qf1_dot", "qf2_dot"), "1/s",
                       "flexible mode rates q_f': eps zeta2 on the reduced model, the state on the arm"),
            SignalInfo("w_F", "fast", "w_F", ("w_F",), tu, "fast stabiliser -K_F zeta (6.30)"),
            SignalInfo("v_F", "fast", "v_F", ("v_F",), tu, "fast robust term (6.34)"),
            SignalInfo("u_F", "fast", "u_F", ("u_F",), tu, "fast command (6.30)"),
            SignalInfo("tau_F", "fast", "tau_F", ("tau_F",), tu,
                       "fast torque (6.10): sat(u_F) on its own channel; sat(u + u_F) - sat(u) on one shared actuator"),
            SignalInfo("delta_F", "fast", "delta_F", ("delta_F",), tu, "tau_F - u_F (6.10)"),
            SignalInfo("nnf_out", "fast_nn", "output", ("nnF",), tu, "NN_F output W_F^T sigma (6.30)"),
            SignalInfo("nnf_wnorm", "fast_nn", "weight_norm", ("||W_F||_F",), "1", "Frobenius norm of W_F"),
            SignalInfo("nnf_W", "fast_nn", "weights", tuple(f"WF[{i}]" for i in range(nwf)), "1",
                       "NN_F second-layer weights W_F [(LF+1)]"),
            SignalInfo("tip", "plant", "tip", ("tip",), "rad",
                       "tip position: the reflected tip q_r - w(L)/L of Sec. 6.2; w(L) = 0 for the pinned-pinned "
                       "modes of Sec. 6.6, so the tip is the joint angle q_r (Figs. 6.3, 6.6, 6.11, 6.14)"),
        ]
    for sig in blocks.PLANTS[plant].SIGNALS:  # the plant's own states beyond [q, q'] (SX_SRC_PLANT)
        out.append(SignalInfo(sig.name, sig.block, sig.name, sig.component_labels(nj), sig.unit, sig.doc))
    sens = blocks.SENSORS.get(sensor)
    for sig in (sens.SIGNALS if sens is not None else ()):  # the measured state y, one per plant state
        out.append(SignalInfo(sig.name, sig.block, sig.name, tuple(f"y_{lab}" for lab in blocks.PLANTS[plant].labels),
                              sig.unit, sig.doc))
    return tuple(out)
