"""The numpy reference engine: the same algorithm as the C core, written for reading.

It mirrors the C core op for op.  The composition and the parts that are not
block kinds are here, one module per C file; every plant, actuator and law
has its reference ops in its own module of :mod:`satexp.blocks`, found
through that package's registry (the twin of ``sx_blocks.c``):

==========================  =========================
module                      C core
==========================  =========================
``sim``                     ``sx_sim.c`` (composition)
``satexp.blocks``           ``sx_blocks.c`` (kind -> block)
``satexp.blocks.plant_*``   ``sx_plant_*.c``
``satexp.blocks.law_*``     ``sx_law_*.c``
``satexp.blocks.actuator_*`` ``sx_actuator.c``
``fast``                    ``sx_fast.c``
``nn``                      ``sx_nn.c``
``rk4``                     ``sx_rk4.c``
``satexp.blocks.linalg``    ``sx_linalg.c``
==========================  =========================

Arithmetic.  Vectors are plain Python lists of floats, and every sum is taken
left to right with ``math`` (C's libm) for exp/sin/cos -- the same operations
in the same order as the C core compiled with ``-ffp-contract=off``.  That is
deliberate: the Appendix A flexible-link parameter set with both NNs on is a
chaotic closed loop (finite-time Lyapunov exponent about 2.7 1/s, see
docs/fidelity.md), where any difference in the last bit grows to O(1) within
the 18 s horizon.  With the same IEEE-754 operations the two engines agree
bit for bit.

Sign conventions follow the text: e = x - x_d for the Brunovsky loop (3.3),
e = q_d - q for the Lagrangian loop (4.2).
"""

from .sim import simulate_reference

__all__ = ["simulate_reference"]
