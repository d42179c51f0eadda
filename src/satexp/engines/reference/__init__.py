"""The numpy reference engine: the same algorithm as the C core, written for reading.

It mirrors the C core block for block, op for op -- one module per C file:

=====================  =========================
reference module       C core
=====================  =========================
``sim``                ``sx_sim.c`` (composition)
``blocks``             ``sx_blocks.c`` (kind -> block)
``plant_pendulum``     ``sx_plant_pendulum.c``
``plant_twolink``      ``sx_plant_twolink.c``
``plant_flexible``     ``sx_plant_flexible.c``
``law_brunovsky``      ``sx_law_brunovsky.c``
``law_lagrange``       ``sx_law_lagrange.c``
``fast``               ``sx_fast.c``
``nn``                 ``sx_nn.c``
``actuators``          ``sx_actuator.c``
``linalg``, ``rk4``    ``sx_linalg.c``, ``sx_rk4.c``
=====================  =========================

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
