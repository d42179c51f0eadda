"""Every number of every shipped spec against the dissertation.

The table below was typed from W. Gao (2005) -- the text (Secs. 3.5, 4.4, 6.6,
eqs. (3.30)-(3.32), (4.25)-(4.28), (6.45)-(6.51)) and the C source of
Appendix A -- NOT copied from experiments/*.toml, satexp.params or any output.
Each entry carries its citation.  Where a spec deliberately departs from the
text (an assumption, or Appendix A's number where the text has none), the
entry says so (``dev=``) with the reason and where it is documented
(docs/fidelity.md), and the documented value is what is tested.

Floats typed identically to the spec compare exactly (``==``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from _book_access import FIELD, FIELD_TYPED, get, kinds, leaf_paths, resolve_cases, shipped_spec_paths, spec_seed, unused


@dataclass(frozen=True)
class B:
    """One number of the book: value, citation, and (if any) the documented deviation."""

    value: Any
    cite: str
    dev: str = ""


@dataclass(frozen=True)
class NA:
    """A Params field that the plant of this spec does not use."""

    why: str


# ------------------------------------------------------------------ pendulum
NOT_FLEXIBLE = {
    name: NA("flexible link only (Ch. 6)")
    for name in ("flex_d", "flex_g", "eps", "AF", "BF", "KffT_inv", "Hff_inv", "Vfr", "Bf", "zeta0",
                 "zeta_hat0", "uF0", "KF", "robust_F", "epsM", "fast_err", "nnf_emod", "nnf_L",
                 "nnf_Gamma", "nnf_h", "nnf_v_range", "nnf_v0_range", "fast_estimator",
                 "arm_M", "arm_D", "arm_K", "arm_B", "arm_qf0", "arm_qf_dot0")
}
NOT_ARM = {name: NA("the coupled arm (6.45) only (plant flexible_arm)")
           for name in ("arm_M", "arm_D", "arm_K", "arm_B", "arm_qf0", "arm_qf_dot0")}
NOT_PENDULUM = {name: NA("pendulum (3.30) only") for name in ("pend_a", "pend_b", "pend_g")}
NOT_TWOLINK = {name: NA("two-link arm (4.25), (4.27) only") for name in ("m1", "m2", "l1", "l2", "td_amp", "td_omega")}
SINE_ONLY = {name: NA("used by reference kind 'sine' only") for name in ("ref_amp", "ref_omega", "ref_phase")}
BANGBANG_ONLY = {name: NA("used by reference kind 'bangbang' only") for name in ("ref_theta_f", "ref_T")}
EVERYWHERE_NA = {"bound": NA("numerical divergence guard of the engines, not a number of the text")}
EVERYWHERE_NA |= {f"sensor.{name}": NA("measurement noise is our extension (issue 15 item 4): the text measures the "
                                       "state exactly, sensor.kind = none on every shipped case (tests/test_sensor.py)")
                  for name in ("kind", "sigma_q", "sigma_qdot", "sigma_fast", "seed")}
NOT_PID = {name: NA("PID law only (Sec. 1.2, experiments/antiwindup.toml)")
           for name in ("antiwindup", "Ki", "Tt", "Kdz", "u_min", "u_max")}
SATURATION_ONLY = {name: NA("used by the other actuator models only (Sec. 3.4, 7.2)")
                   for name in ("dz_right", "dz_left", "dz_slope_right", "dz_slope_left", "backlash", "rate", "t_fail")}

HORIZON_20 = ("ASSUMPTION: the text states no simulated time; 20 s is assumed "
              "(docs/fidelity.md 'Horizons', the spec's [experiment].assumptions)")

PENDULUM_ALL: dict[str, Any] = {
    "plant": B("pendulum", "Sec. 3.5: 'generalized pendulum' (3.30)"),
    "law": B("brunovsky", "Sec. 3.1-3.2: Brunovsky form (3.1), e = x - x_d (3.3), r = K^T e (3.4), w (3.9)"),
    "dt": B(0.001, "Sec. 3.5: 'integration time step/sampling interval is using 0.001'"),
    "t_final": B(20.0, "Sec. 3.5 (no horizon given)", dev=HORIZON_20),
    "open_loop": B(False, "Sec. 3.5: closed loop (3.9), Fig. 3.1"),
    "act_kind": B("saturation", "(1.1): the text simulates ideal saturation only"),
    "tau_max": B(5.0, "(3.31): tau_max = 5"),
    "tau_min": B(-5.0, "(3.31): tau_min = -5"),
    "slope": B(1.0, "(3.31): m = 1"),
    "ref_kind": B("sine", "Sec. 3.5: desired trajectory x1(t) = sin(t), x2(t) = cos(t)"),
    "ref_amp": B([1.0], "Sec. 3.5: x1d = sin(t) (amplitude 1)"),
    "ref_omega": B(1.0, "Sec. 3.5: x1d = sin(t) (frequency 1)"),
    "ref_phase": B([0.0], "Sec. 3.5: x1d = sin(t) (no phase)"),
    "pend_a": B(5.0, "(3.30): x2' = -5 x1^3 - 2 x2 + tau"),
    "pend_b": B(2.0, "(3.30): x2' = -5 x1^3 - 2 x2 + tau"),
    "pend_g": B(1.0, "(3.30): x2' = ... + tau, g(x) = 1"),
    "x0": B([0.0, 0.0], "Sec. 3.5: 'Initial conditions are [0, 0]^T'"),
    "Kv": B([10.0], "Sec. 3.5: K_v = 10"),
    "lam": B([2.0, 1.0], "Sec. 3.5: K = [2, 1]^T in r = K^T e (3.4)"),
    "fhat": B(True, "Sec. 3.5: 'we choose ... f^ = f'"),
    "robust": B(False, "Sec. 3.5: 'we choose the robust term v = 0'"),
    "fM": B(0.0, "Sec. 3.5: v = 0, i.e. f_M = 0 in (3.17)"),
    "tauM": B(0.0, "(4.14) tau_M is the two-link disturbance bound; Ch. 3 has none (3.17)"),
    "nn_emod": B(True, "(3.18): e-modification term -k S |r| W"),
    "nn_L": B(10, "Sec. 3.5: 'four, ten and one neurons at the input, hidden and output layers'"),
    "nn_S": B(5.0, "(3.32): S = 5"),
    "nn_k": B(0.0001, "(3.32): k = 0.0001"),
    "nn_v_range": B((-1.0, 1.0), "Sec. 3.5: V 'uniformly randomly distributed between -1 and +1'"),
    "nn_v0_range": B((-15.0, 15.0), "Sec. 3.5: v0 'uniformly randomly distributed between -15 and +15'"),
    "nn_in": B(4, "Sec. 3.5: four input neurons, x_NN = [x_d, e] (Sec. 3.3)"),
    "nj": B(1, "Sec. 3.5: one output neuron; SISO plant (3.1)"),
    "fast_on": B(False, "no fast subsystem outside Ch. 6"),
    "nnf_on": B(False, "no NN_F outside Ch. 6"),
    **NOT_FLEXIBLE, **NOT_TWOLINK, **BANGBANG_ONLY, **EVERYWHERE_NA, **NOT_PID, **SATURATION_ONLY,
}

# ------------------------------------------------------------------ two-link
TWOLINK_ALL: dict[str, Any] = {
    "plant": B("twolink", "Sec. 4.4: planar two-link arm (4.1), Fig. 4.2"),
    "law": B("lagrange", "Sec. 4.2: e = q_d - q (4.2), r = e' + Lambda e (4.3), w = f^ - v + K_v r (4.7)"),
    "dt": B(0.001, "Sec. 4.4: 'integration time step/sampling interval is using 0.001'"),
    "t_final": B(20.0, "Sec. 4.4 (no horizon given)", dev=HORIZON_20),
    "open_loop": B(False, "Sec. 4.4: closed loop (4.7), Fig. 4.1"),
    "act_kind": B("saturation", "(1.1): the text simulates ideal saturation only"),
    "tau_max": B(10.0, "(4.26): tau_max = 10"),
    "tau_min": B(-10.0, "(4.26): tau_min = -10"),
    "slope": B(1.0, "(4.26): m = 1"),
    "ref_kind": B("sine", "Sec. 4.4: 'periodic sinusoidal trajectory q_d1 = sin(t), q_d2 = cos(t)'"),
    "ref_amp": B([1.0, 1.0], "Sec. 4.4: q_d1 = sin(t), q_d2 = cos(t) (amplitude 1)"),
    "ref_omega": B(1.0, "Sec. 4.4: q_d1 = sin(t), q_d2 = cos(t) (frequency 1)"),
    "ref_phase": B([0.0, math.pi / 2], "Sec. 4.4: q_d2 = cos(t) = sin(t + pi/2)"),
    "m1": B(1.8, "(4.25): m1 = 1.8"),
    "m2": B(2.0, "(4.25): m2 = 2.0"),
    "l1": B(1.0, "(4.25): l1 = 1.0"),
    "l2": B(1.0, "(4.25): l2 = 1.0"),
    "td_amp": B([2.0, 2.0], "(4.27): tau_d = [2 sin t, 2 cos t]^T"),
    "td_omega": B(1.0, "(4.27): tau_d = [2 sin t, 2 cos t]^T"),
    "x0": B([0.0, 0.0, 0.0, 0.0], "Sec. 4.4: 'initially at rest ... q1 = 0, q2 = 0'"),
    "Kv": B([500.0, 500.0], "Sec. 4.4: K_v = diag{500, 500}"),
    "lam": B([10.0, 10.0], "Sec. 4.4: Lambda = diag{10, 10}"),
    "fhat": B(False, "Sec. 4.4: 'we choose ... f^ = 0'"),
    "robust": B(False, "Sec. 4.4: 'we choose the robust term v = 0'"),
    "fM": B(0.0, "Sec. 4.4: v = 0, i.e. f_M = 0 in (4.14)"),
    "tauM": B(0.0, "Sec. 4.4: v = 0, i.e. tau_M = 0 in (4.14)"),
    "nn_emod": B(True, "(4.15): e-modification term -k S ||r|| W"),
    "nn_L": B(40, "Sec. 4.4: 'eight, forty and two neurons at the input, hidden and output layers'"),
    "nn_S": B(2.0, "(4.28): S = 2"),
    "nn_k": B(0.002, "(4.28): k = 0.002"),
    "nn_v_range": B((-1.0, 1.0), "Sec. 4.4: V 'uniformly randomly distributed between -1 and +1'"),
    "nn_v0_range": B((-15.0, 15.0), "Sec. 4.4: v0 'uniformly randomly distributed between -15 and +15'"),
    "nn_in": B(8, "Sec. 4.4: eight input neurons, x_NN = [q_d, q_d', e, e'] (Sec. 4.2)"),
    "nj": B(2, "Sec. 4.4: two output neurons, two joints"),
    "fast_on": B(False, "no fast subsystem outside Ch. 6"),
    "nnf_on": B(False, "no NN_F outside Ch. 6"),
    **NOT_FLEXIBLE, **NOT_PENDULUM, **BANGBANG_ONLY, **EVERYWHERE_NA, **NOT_PID, **SATURATION_ONLY,
}

# --------------------------------------------------------- flexible (common)
FLEX_ALL: dict[str, Any] = {
    "plant": B("flexible", "Sec. 6.6: single flexible link, two flexible modes (6.45)"),
    "law": B("brunovsky", "Appendix A: r = Lambda[0]*e[0] + Lambda[1]*e[1], w = (-Fhat - Yd - Kv*r + vR)/g",
             dev="Appendix A's slow loop (the Ch. 3 form (3.9) with g = 0.4541) instead of the text's "
                 "(6.12)-(6.16); docs/fidelity.md 'Slow loop of Ch. 6' (the text's form is law = lagrange)"),
    "dt": B(0.001, "Sec. 6.6: 'integration time step is using 0.001'; Appendix A #define time_step 0.001"),
    "open_loop": B(False, "Sec. 6.6: closed-loop PD / NN cases"),
    "eps": B(0.26, "(6.46): eps = 0.26; Appendix A epsilon = 0.26"),
    "act_kind": B("saturation", "(1.1): the text simulates ideal saturation only"),
    "tau_max": B(2.5, "(6.47): tau_max = 2.5; Appendix A saturationlimit = 2.50000000"),
    "tau_min": B(-2.5, "(6.47): tau_min = -2.5"),
    "slope": B(1.0, "(6.47): m = 1; Appendix A slope = 1"),
    "flex_d": B(0.0091, "Appendix A flexibleR_dyn: xdot[1] = -0.0091*x1 + 0.4541*tau0; Fhat = -0.0091*x[1]"),
    "flex_g": B(0.4541, "Appendix A flexibleR_dyn: xdot[1] = -0.0091*x1 + 0.4541*tau0; g = 0.4541"),
    "fhat": B(True, "Appendix A: Fhat = -0.0091*x[1] (= f of flexibleR_dyn)"),
    "AF": B([0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, -2238.1, 13051.0, 0.0, 0.0, 815.7292, -6860.2, 0.0, 0.0],
            "Appendix A: AF[4][4] = {0, 0, 1, 0, 0, 0, 0, 1, -2238.1, 13051, 0, 0, 815.7292, -6860.2, 0, 0}"),
    "BF": B([0.0, 0.0, 3.249, 14.7183], "Appendix A: BF[4][1] = {0, 0, 3.249, 14.7183}"),
    "KffT_inv": B([1.0511, 0.0, 0.0, 0.0657], "Appendix A: Kff_tilda_inv[2][2] = {1.0511, 0, 0, 0.0657}"),
    "Hff_inv": B([0.001386, 0.002637, 0.002637, 0.007235],
                 "Appendix A: Hff_bar_inv[2][2] = {0.001386, .002637, 0.002637, 0.007235}"),
    "Vfr": B([-0.042, 0.337], "Appendix A: VfrI_bar[2][1] = {-0.042, 0.337} (used as Vfr1_bar)"),
    "Bf": B([3.2497, 14.7183], "Appendix A: Bf1_bar[2][1] = {3.2497, 14.7183}"),
    "x0": B([0.0, 0.0], "Appendix A: for (i=0; i<ns; i++) x[i] = 0.0"),
    "zeta0": B([0.1, 0.1, 0.1, 0.1], "Appendix A: for (i=0; i<nsF; i++) xF[i] = 0.1"),
    "zeta_hat0": B([-0.001, -0.001, -0.001, -0.001], "Appendix A: for (i=0; i<nsFE; i++) xFE[i] = -0.001"),
    "uF0": B(1.0, "Appendix A: uF[0][0] = 1 (initialization for NNF)"),
    "tauM": B(0.0, "(6.22): v_R = -f_M sign(r) has no tau_M term"),
    "nn_emod": B(True, "(6.23) / Appendix A weights_W: - k1*tuning_S*norm_r*W"),
    "nnf_emod": B(True, "(6.35) / Appendix A weights_WF: - h*tuning_G*norm_zeta_tilda*WF"),
    "nn_L": B(10, "Sec. 6.6: NN_R 'four, ten and one neurons'; Appendix A #define N2 10"),
    "nnf_L": B(20, "Sec. 6.6: NN_F 'four, twenty and one neurons'; Appendix A #define NF2 20"),
    "nn_v_range": B((-1.0, 1.0), "Sec. 6.6: V_R between -1 and +1; Appendix A V_min = -1.0; V_max = 1.0"),
    "nn_v0_range": B((-20.0, 20.0), "Sec. 6.6: v0 between -20 and +20; Appendix A v0_min = -20.0; v0_max = 20.0"),
    "nnf_v_range": B((-1.0, 1.0), "Sec. 6.6: V_F between -1 and +1; Appendix A VF_min = -1.0; VF_max = 1.0"),
    "nn_in": B(4, "Sec. 6.6: NN_R four input neurons; Appendix A #define N1 4 ([qd, qdp, e, edot])"),
    "nnf_in": B(9, "Appendix A: #define NF1 9, x_NNF = [xF, zeta_tilda, uF]",
                dev="Sec. 6.6 says NN_F has four input neurons; Appendix A's 9 inputs are used "
                    "(docs/fidelity.md 'NN_F input')"),
    "nj": B(1, "Sec. 6.6: one output neuron; a single link"),
    "fast_estimator": B("stable", "(6.31)-(6.32): A_S = A_F - B_F K_F stable; the text gives no estimator",
                        dev="the estimator zeta_hat is derived from (6.31)-(6.32) (docs/fidelity.md "
                            "'Estimator of zeta'); Appendix A's flexibleFE_dyn is the 'appendix' variant"),
    **NOT_PENDULUM, **NOT_TWOLINK, **NOT_ARM, **EVERYWHERE_NA, **NOT_PID, **SATURATION_ONLY,
}
# the coupled arm (6.45), typed from Sec. 6.6
ARM_645: dict[str, Any] = {
    "plant": B("flexible_arm", "Sec. 6.6: 'A single link flexible arm ... The model with two flexible modes' (6.45)",
               dev="the coupled arm as the truth plant, where Appendix A simulates the reduced model "
                   "(docs/fidelity.md 'Flexible-link model')"),
    "arm_M": B([2.2024, 0.0517, 0.0410, 0.0517, 0.0026, 0.0036, 0.0410, 0.0036, 0.0080], "(6.45): M"),
    "arm_D": B([0.0200, 0.0013, 0.0027, 0.0013, 0.0001, 0.0002, 0.0027, 0.0002, 0.0004], "(6.45): D"),
    "arm_K": B([0.0, 0.0, 0.0, 0.0, 14.0733, 0.0, 0.0, 0.0, 225.1734], "(6.45): K"),
    "arm_B": B([1.0000, 0.0668, 0.1337], "(6.45): B"),
    "arm_qf0": B([0.0, 0.0], "Sec. 6.6 (no initial condition given)",
                 dev="ASSUMPTION: the arm starts at rest, undeformed (docs/fidelity.md 'Flexible-link model')"),
    "arm_qf_dot0": B([0.0, 0.0], "Sec. 6.6 (no initial condition given)",
                     dev="ASSUMPTION: the arm starts at rest (docs/fidelity.md 'Flexible-link model')"),
    "zeta0": NA("reduced model's initial fast state; the arm starts from arm_qf0, arm_qf_dot0"),
}
TEXT_KF = [-0.01085, 0.1223, 0.0047, 0.0474]
APPENDIX_KF = [-0.18479716427186, 1.12229191902755, 0.04679366635748, 0.47433958126960]
FLEX_SINE_INACTIVE = "; inactive in this case (NN off)"

FLEX_SINE_ALL: dict[str, Any] = {
    **FLEX_ALL,
    "t_final": B(18.0, "Appendix A: #define tfinal 18 (Sec. 6.6.1 gives none)"),
    "ref_kind": B("sine", "Sec. 6.6.1: x1(t) = sin(t), x2(t) = cos(t); Appendix A xd[0] = amp*sin(omega*t)"),
    "ref_amp": B([1.0], "Sec. 6.6.1: x1d = sin(t); Appendix A double amp = 1.0"),
    "ref_omega": B(1.0, "Sec. 6.6.1: x1d = sin(t); Appendix A double omega = 1"),
    "ref_phase": B([0.0], "Sec. 6.6.1: x1d = sin(t) (no phase)"),
    "fast_on": B(True, "Sec. 6.6.1: composite control with the fast stabiliser K_F (6.30)"),
    **BANGBANG_ONLY,
}
FLEX_SINE_TEXT: dict[str, Any] = {
    "Kv": B([12.0], "Sec. 6.6.1: K_v = 12"),
    "lam": B([1.0, 1.0], "Sec. 6.6.1: Lambda = [1, 1]^T"),
    "KF": B(TEXT_KF, "Sec. 6.6.1: K_f = [-0.01085 0.1223 0.0047 0.0474]"),
    "fast_err": B("zeta", "(6.35): NN_F tuned on zeta"),
    "nnf_v0_range": B((-15.0, 16.0), "Sec. 6.6: NN_F v0 'uniformly randomly distributed between -15 and +16'"),
}
FLEX_SINE_APPX: dict[str, Any] = {
    "Kv": B([10.0], "Appendix A: Kv = 10.0"),
    "lam": B([2.0, 1.0], "Appendix A: Lambda[0] = 2.0; Lambda[1] = 1.0"),
    "KF": B(APPENDIX_KF, "Appendix A: KpF[1][2] = {-0.18479716427186, 1.12229191902755}, "
                         "KdF[1][2] = {0.04679366635748, 0.47433958126960}; wF = -KpF zeta12 - KdF zeta34"),
    "fast_err": B("zeta_tilde", "Appendix A: tau_WF = G*sigmaF*BF'*p*zeta_tilda with p = I (weights_WF)"),
    "robust": B(False, "Appendix A: vR = -fMx*signr; then vR = 0;"),
    "fM": B(1.5, "Appendix A: double fMx = 1.5 (then zeroed)"),
    "robust_F": B(False, "Appendix A: for(...) vF[i][j] = 0; (the robust term is zeroed)"),
    "epsM": B(0.01, "(6.49): eps_M = 0.01 (inherited from the text set)",
              dev="Appendix A has no eps_M (its vF = Kr*zeta_tilda + Kw*norm_WF*zeta_tilda, zeroed); "
                  "unused here since robust_F = false (docs/fidelity.md sec. 2 table)"),
    "nn_S": B(20.0, "Appendix A: double tuning_S = 20"),
    "nn_k": B(2.0, "Appendix A: double k1 = 2"),
    "nnf_Gamma": B(18.0, "Appendix A: double tuning_G = 18"),
    "nnf_h": B(0.2, "Appendix A: double h = 0.2"),
    "nnf_v0_range": B((-15.0, 15.0), "Appendix A: vF0_min = -15.0; vF0_max = 15.0"),
    "fast_estimator": B("appendix", "Appendix A flexibleFE_dyn: xdot = (1/eps)(AS x + BF*(tauF + NNF)), tauF = uF",
                        dev="AS replaced by the stable A_S = A_F - B_F K_F (6.32) (docs/fidelity.md A6)"),
}
FLEX_SINE = {
    "pd": {
        **FLEX_SINE_ALL, **FLEX_SINE_TEXT,
        "robust": B(False, "Sec. 6.6.1: 'with PD controller only'"),
        "robust_F": B(False, "Sec. 6.6.1: 'with PD controller only'"),
        "nn_on": B(False, "Sec. 6.6.1: 'The simulation results with PD controller only' (Figs. 6.3-6.5)"),
        "nnf_on": B(False, "Sec. 6.6.1: PD controller only"),
        "nn_S": B(35.0, "(6.48): S = 35" + FLEX_SINE_INACTIVE),
        "nn_k": B(0.6, "(6.48): k = 0.6" + FLEX_SINE_INACTIVE),
        "fM": B(0.0, "(6.48): f_M = 0.0" + FLEX_SINE_INACTIVE),
        "nnf_Gamma": B(0.001, "(6.49): Gamma = 0.001" + FLEX_SINE_INACTIVE),
        "nnf_h": B(0.000001, "(6.49): h = 0.000001" + FLEX_SINE_INACTIVE),
        "epsM": B(0.01, "(6.49): eps_M = 0.01" + FLEX_SINE_INACTIVE),
    },
    "nn": {
        **FLEX_SINE_ALL, **FLEX_SINE_TEXT,
        "nn_on": B(True, "Sec. 6.6.1: 'With the NN saturation compensation included' (Figs. 6.6-6.8)"),
        "nnf_on": B(True, "Sec. 6.6.1: NN_R and NN_F (6.48), (6.49)"),
        "nn_S": B(35.0, "(6.48): S = 35"),
        "nn_k": B(0.6, "(6.48): k = 0.6"),
        "robust": B(True, "(6.16), (6.22) with f_M = 0.0 (6.48), i.e. v_R = 0 "
                          "(docs/fidelity.md 'flexible_sine cases')"),
        "fM": B(0.0, "(6.48): f_M = 0.0"),
        "nnf_Gamma": B(0.001, "(6.49): Gamma = 0.001"),
        "nnf_h": B(0.000001, "(6.49): h = 0.000001"),
        "robust_F": B(True, "(6.30), (6.34) with eps_M = 0.01 (6.49)"),
        "epsM": B(0.01, "(6.49): eps_M = 0.01"),
    },
    "pd_appendix": {
        **FLEX_SINE_ALL, **FLEX_SINE_APPX,
        "nn_on": B(False, "Appendix A: NN[0][0] = 0; (NN_R output zeroed)"),
        "nnf_on": B(False, "Appendix A: NNF[0][0] = 0; (NN_F output zeroed)"),
    },
    "nn_appendix": {
        **FLEX_SINE_ALL, **FLEX_SINE_APPX,
        "nn_on": B(True, "Appendix A: NN = WT*sigma fed forward, u_bar = w - NN[0][0] (the (6.19) compensator)",
                   dev="Appendix A as printed zeroes the output (NN[0][0] = 0;); this case feeds it forward "
                       "(docs/fidelity.md A3, 'flexible_sine cases')"),
        "nnf_on": B(True, "Appendix A: uF = wF - NNF (the (6.30) compensator)",
                    dev="Appendix A as printed zeroes the output (NNF[0][0] = 0;); this case feeds it forward "
                        "(docs/fidelity.md A3, 'flexible_sine cases')"),
    },
}

# ----------------------------------------------------------- flexible_accel
PROFILE = ("ASSUMPTION: Sec. 6.6.2 cites the profile of Lewis, Jagannathan and Yesildirek (1999) without "
           "numbers; rest-to-rest bang-bang, theta_f = 1 rad, T = 2 s (docs/fidelity.md 'Acceleration profile')")
ACCEL_BASE = "; inherited from the flexible base (Sec. 6.6.1), inactive in this case"
FLEX_ACCEL_ALL: dict[str, Any] = {
    **FLEX_ALL,
    "t_final": B(18.0, "Appendix A: #define tfinal 18",
                 dev="ASSUMPTION: Sec. 6.6.2 gives no horizon; Appendix A's tfinal is reused "
                     "(docs/fidelity.md 'Acceleration profile', the spec's assumptions)"),
    "ref_kind": B("bangbang", "Sec. 6.6.2: 'desired acceleration/deceleration profile'", dev=PROFILE),
    "ref_theta_f": B(1.0, "Sec. 6.6.2 (no numbers)", dev=PROFILE),
    "ref_T": B(2.0, "Sec. 6.6.2 (no numbers)", dev=PROFILE),
    "fast_err": B("zeta", "(6.35): NN_F tuned on zeta"),
    "nnf_v0_range": B((-15.0, 16.0), "Sec. 6.6: NN_F v0 'uniformly randomly distributed between -15 and +16'"),
    "nn_on": B(False, "Sec. 6.6.2: no NN compensator in this case"),
    "nnf_on": B(False, "Sec. 6.6.2: no NN compensator in this case"),
    "nn_S": B(35.0, "(6.48): S = 35" + ACCEL_BASE),
    "nn_k": B(0.6, "(6.48): k = 0.6" + ACCEL_BASE),
    "fM": B(0.0, "(6.48): f_M = 0.0" + ACCEL_BASE),
    "nnf_Gamma": B(0.001, "(6.49): Gamma = 0.001" + ACCEL_BASE),
    "nnf_h": B(0.000001, "(6.49): h = 0.000001" + ACCEL_BASE),
    "epsM": B(0.01, "(6.49): eps_M = 0.01" + ACCEL_BASE),
    **SINE_ONLY,
}
FLEX_ACCEL = {
    "open_loop": {
        **FLEX_ACCEL_ALL,
        "open_loop": B(True, "Sec. 6.6.2: 'used for the open-loop testing' (Figs. 6.9, 6.10)",
                       dev="ASSUMPTION: how the open loop is driven is not given; feedforward along the "
                           "reference (docs/fidelity.md 'Open loop (Sec. 6.6.2)')"),
        "fast_on": B(False, "Sec. 6.6.2 open loop", dev="ASSUMPTION: no fast stabiliser in the open loop "
                     "(docs/fidelity.md 'Open-loop case (Sec. 6.6.2)')"),
        "robust": B(False, "Sec. 6.6.2 open loop: no feedback"),
        "robust_F": B(False, "Sec. 6.6.2 open loop: no feedback"),
        "Kv": B([12.0], "Sec. 6.6.1: K_v = 12" + ACCEL_BASE),
        "lam": B([1.0, 1.0], "Sec. 6.6.1: Lambda = [1, 1]^T" + ACCEL_BASE),
        "KF": B(TEXT_KF, "Sec. 6.6.1/6.6.2: K_F = [-0.01085 0.1223 0.0047 0.0474]" + ACCEL_BASE),
    },
    "pd": {
        **FLEX_ACCEL_ALL,
        "fast_on": B(True, "Sec. 6.6.2: PD with K_F (composite control (6.30))"),
        "robust": B(False, "Sec. 6.6.2: 'results with PD controller only'"),
        "robust_F": B(False, "Sec. 6.6.2: PD controller only"),
        "Kv": B([15.0], "Sec. 6.6.2: K_v = 15"),
        "lam": B([2.0, 1.0], "Sec. 6.6.2: Lambda = [2, 1]^T"),
        "KF": B(TEXT_KF, "Sec. 6.6.2: K_F = [-0.01085 0.1223 0.0047 0.0474]"),
    },
}
FLEX_SINE["pd_arm"] = {**FLEX_SINE["pd"], **ARM_645}
FLEX_SINE["nn_arm"] = {**FLEX_SINE["nn"], **ARM_645}
FLEX_ACCEL["nn"] = {
    **FLEX_ACCEL["pd"],
    "nn_on": B(True, "Sec. 6.6.2: 'With the NN saturation compensation included' (Figs. 6.14-6.16)"),
    "nnf_on": B(True, "Sec. 6.6.2: NN_R and NN_F (6.50), (6.51)"),
    "nn_k": B(0.08, "(6.50): k = 0.08"),
    "nn_S": B(20.0, "(6.50): S = 20"),
    "robust": B(True, "(6.22) with f_M = 1.5 (6.50)"),
    "fM": B(1.5, "(6.50): f_M = 1.5"),
    "nnf_h": B(0.0001, "(6.51): h = 0.0001"),
    "nnf_Gamma": B(0.001, "(6.51): Gamma = 0.001"),
    "robust_F": B(True, "(6.34) with eps_M = 1 (6.51)"),
    "epsM": B(1.0, "(6.51): eps_M = 1"),
}

FLEX_ACCEL["pd_arm"] = {**FLEX_ACCEL["pd"], **ARM_645}
FLEX_ACCEL["nn_arm"] = {**FLEX_ACCEL["nn"], **ARM_645}
# issue 15: the arm with the text's own law form and Appendix A's K_F; the limit cycle over 300 s; the
# fast robust term (6.34) alone
FLEX_SINE["pd_arm_616"] = {
    **FLEX_SINE["pd_arm"],
    "law": B("lagrange", "(6.12)-(6.16): e = q_d - q, r = e' + Lambda e, w = f^ - v_R + K_v r"),
    "lam": B([1.0], "Sec. 6.6.1: Lambda = 1 (6.13)"),
    "KF": B(APPENDIX_KF, "Appendix A: KpF, KdF"),
}
FLEX_SINE["pd_arm_long"] = {**FLEX_SINE["pd_arm"], "t_final": B(
    300.0, "Appendix A: tfinal 18", dev="ASSUMPTION: 300 s, the limit cycle's envelope levels off (issue 15)")}
FLEX_ACCEL["pd_arm_fast_robust"] = {
    **FLEX_ACCEL["pd_arm"],
    "robust_F": B(True, "(6.34) with eps_M = 1 (6.51)"),
    "epsM": B(1.0, "(6.51): eps_M = 1"),
}

BOOK: dict[str, dict[str, dict[str, Any]]] = {
    "pendulum": {
        "pd": {**PENDULUM_ALL, "nn_on": B(False, "Sec. 3.5: Figs. 3.2, 3.3 'without the saturation compensator'")},
        "nn": {**PENDULUM_ALL, "nn_on": B(True, "Sec. 3.5: 'With the NN saturation compensation included' (3.32)")},
    },
    "twolink": {
        "pd": {**TWOLINK_ALL, "nn_on": B(False, "Sec. 4.4: Figs. 4.3, 4.4 'without the saturation compensator'")},
        "nn": {**TWOLINK_ALL, "nn_on": B(True, "Sec. 4.4: Figs. 4.5-4.7 'with saturation compensator' (4.28)")},
    },
    "flexible_sine": FLEX_SINE,
    "flexible_accel": FLEX_ACCEL,
}


# ------------------------------------------- the comparison experiments (issue #8)
# Their plants, gains and NN numbers are the text's (the tables above, reused);
# what the text does not give is marked ASSUMPTION and recomputed here from the
# book's numbers by the rule the spec states, not copied from the spec.
HORIZON_10 = "ASSUMPTION: 10 s horizon on every plant (the spec's [experiment].assumptions)"
TUNING = ("ASSUMPTION: Ki = Kp/Ti, Ti = 4 Td, Tt = sqrt(Ti Td), Kp = Kv k1, Td = 1/k1 from the text's PD gains "
          "(docs/fidelity.md Sec. 5.1)")
LIMITS_KNOWN = "ASSUMPTION: the classical schemes are told the actuator limits (docs/fidelity.md Sec. 5.1)"
PID_INACTIVE = {name: NA("PID law only; inactive in the PD / NN cases") for name in ("antiwindup", "Ki", "Tt", "Kdz")}


def _pid_book(kv: float, k1: float, nj: int, lim: float, lim_cite: str) -> dict[str, Any]:
    kp, td = kv * k1, 1.0 / k1
    ti = 4.0 * td
    return {"Ki": B([kp / ti] * nj, f"Sec. 1.2 (no gains); Kv = {kv}, k1 = {k1} of the text", dev=TUNING),
            "Tt": B(math.sqrt(ti * td), "Sec. 1.2: tracking time constant (no value)", dev=TUNING),
            "Kdz": B(100.0, "Sec. 1.2: the limited integrator's dead-zone gain, 'sufficiently high' (no value)",
                     dev="ASSUMPTION: Kdz = 100 1/s (docs/fidelity.md Sec. 5.1)"),
            "u_max": B(lim, lim_cite, dev=LIMITS_KNOWN), "u_min": B(-lim, lim_cite, dev=LIMITS_KNOWN)}


STEP_DEV = ("ASSUMPTION: setpoint case of Sec. 1.2 (no numbers in the text): step 0.8 rad, no model, limits "
            "tightened to 3 N m (docs/fidelity.md Sec. 5.1)")
STEP = {"ref_kind": B("step", "Sec. 1.2: step response", dev=STEP_DEV),
        "ref_amp": B([0.8], "Sec. 1.2 (no numbers)", dev=STEP_DEV),
        "ref_omega": NA("used by reference kind 'sine' only"), "ref_phase": NA("used by reference kind 'sine' only"),
        "fhat": B(False, "Sec. 3.5 has f^ = f", dev=STEP_DEV),
        "tau_max": B(3.0, "(3.31) has 5", dev=STEP_DEV), "tau_min": B(-3.0, "(3.31) has -5", dev=STEP_DEV)}
AW_GROUPS = {  # group -> (pd case of the text, nn case of the text, overrides, Kv, k1, nj, limit, its cite)
    "pend": (BOOK["pendulum"]["pd"], BOOK["pendulum"]["nn"], {}, 10.0, 2.0, 1, 5.0, "(3.31)"),
    "step": (BOOK["pendulum"]["pd"], BOOK["pendulum"]["nn"], STEP, 10.0, 2.0, 1, 3.0, "the tightened limit"),
    "arm": (BOOK["twolink"]["pd"], BOOK["twolink"]["nn"], {}, 500.0, 10.0, 2, 10.0, "(4.26)"),
    "flex": (FLEX_SINE["pd"], FLEX_SINE["nn"], {}, 12.0, 1.0, 1, 2.5, "(6.47)"),
}
ANTIWINDUP_SCHEMES = ("none", "vlpi", "conditional", "limited", "tracking_a", "tracking_b", "modified_tracking",
                      "vlpi_zero")
ANTIWINDUP_BOOK: dict[str, dict[str, Any]] = {}
for _g, (_pd, _nn, _over, _kv, _k1, _nj, _lim, _lc) in AW_GROUPS.items():
    _common = {"t_final": B(10.0, "Secs. 3.5/4.4/6.6 use 20 s / 18 s", dev=HORIZON_10),
               **_pid_book(_kv, _k1, _nj, _lim, _lc), **_over}
    ANTIWINDUP_BOOK[f"{_g}_pd"] = {**_pd, **_common, **PID_INACTIVE}
    ANTIWINDUP_BOOK[f"{_g}_nn"] = {**_nn, **_common, **PID_INACTIVE}
    for _s in ANTIWINDUP_SCHEMES:
        ANTIWINDUP_BOOK[f"{_g}_{_s}"] = {
            **_pd, **_common,
            "law": B("pid", "Sec. 1.2: PID = the text's PD law plus an integral term (docs/fidelity.md Sec. 5.1)"),
            "antiwindup": B(_s, "Sec. 1.2 (Figs. 1.3-1.5)")}

ACT_DEV = "ASSUMPTION: the text gives no numbers for this actuator model (the spec's assumptions)"


def _act_book(kind: str, lim: float) -> dict[str, Any]:
    na = {k: NA(f"not used by actuator kind {kind!r}") for k in SATURATION_ONLY}
    if kind == "sat":
        return na
    if kind == "gain":
        return {**na, "slope": B(0.5, "(1.1): slope m; the text simulates m = 1 only", dev=ACT_DEV)}
    if kind == "deadzone":
        return {**na, "act_kind": B("deadzone", "Sec. 3.4, 7.2: dead zone", dev=ACT_DEV),
                "dz_right": B(lim / 10, "10 % of tau_max", dev=ACT_DEV), "dz_left": B(-lim / 10, "", dev=ACT_DEV),
                "dz_slope_right": B(1.0, "unit slope", dev=ACT_DEV), "dz_slope_left": B(1.0, "", dev=ACT_DEV)}
    if kind == "backlash":
        return {**na, "act_kind": B("backlash", "Sec. 3.4, 7.2: backlash", dev=ACT_DEV),
                "backlash": B(lim / 10, "10 % of tau_max", dev=ACT_DEV)}
    if kind == "rate":
        return {**na, "act_kind": B("rate_limit", "Sec. 1.1: 'the magnitude and the rate'", dev=ACT_DEV),
                "rate": B(2 * lim, "full range in one second", dev=ACT_DEV)}
    return {**na, "act_kind": B("lock_in_place", "Sec. 7.2: lock-in-place failures", dev=ACT_DEV),
            "t_fail": B(5.0, "failure at 5 s", dev=ACT_DEV)}


ACTUATORS_BOOK: dict[str, dict[str, Any]] = {}
for _g, (_pd, _nn, _lim) in {"pend": (BOOK["pendulum"]["pd"], BOOK["pendulum"]["nn"], 5.0),
                             "flex": (FLEX_SINE["pd"], FLEX_SINE["nn"], 2.5)}.items():
    for _a in ("sat", "gain", "deadzone", "backlash", "rate", "lock"):
        _common = {"t_final": B(10.0, "Secs. 3.5/6.6 use 20 s / 18 s", dev=HORIZON_10), **_act_book(_a, _lim)}
        ACTUATORS_BOOK[f"{_g}-{_a}_pd"] = {**_pd, **_common}
        ACTUATORS_BOOK[f"{_g}-{_a}_nn"] = {**_nn, **_common}
BOOK["antiwindup"] = ANTIWINDUP_BOOK
BOOK["actuators"] = ACTUATORS_BOOK


# ---------------------------------------------------------------- comparison
def _norm(v: Any) -> Any:
    """Comparable form: bools stay bools, numbers become floats, sequences tuples."""
    if isinstance(v, (bool, np.bool_)):
        return ("bool", bool(v))
    if isinstance(v, (int, float, np.integer, np.floating)):
        return float(v)
    if isinstance(v, (list, tuple, np.ndarray)):
        return tuple(_norm(x) for x in v)
    return v


def _same(expected: Any, got: Any) -> bool:
    return _norm(expected) == _norm(got)


CASES = [(spec, case) for spec in BOOK for case in BOOK[spec]]


def _book_kinds() -> tuple[set[str], set[str], set[str]]:
    """The plants, actuator kinds and laws the table's cases run."""
    shipped = shipped_spec_paths()
    resolved = {spec: resolve_cases(spec) for spec in BOOK if spec in shipped}
    ks = [kinds(resolved[spec][case]) for spec, case in CASES if spec in resolved and case in resolved[spec]]
    return {k[0] for k in ks}, {k[1] for k in ks}, {k[2] for k in ks}


def _new_kind(p: Any, book: tuple[set[str], set[str], set[str]]) -> bool:
    """A case that runs a block kind none of the table's cases runs: a kind the text does not have
    (a new plant, actuator or law of docs/extending.md), checked by its own oracle test and by the
    C-against-reference comparison, not by this table."""
    return any(k not in known for k, known in zip(kinds(p), book))


def test_table_covers_every_shipped_spec_and_case() -> None:
    """Every case of the table is shipped; a shipped case outside the table runs a new block kind."""
    shipped = {name: resolve_cases(name) for name in shipped_spec_paths()}
    missing = sorted(set(BOOK) - set(shipped))
    assert not missing, f"the book table has specs {missing} that are not shipped"
    book = _book_kinds()
    for name, cases in shipped.items():
        table = set(BOOK.get(name, {}))
        assert table <= set(cases), f"{name}: table cases {sorted(table - set(cases))} are not shipped"
        extra = sorted(c for c in set(cases) - table if not _new_kind(cases[c], book))
        assert not extra, (
            f"{name}: shipped cases {extra} run only block kinds of the text: type their numbers "
            "from the dissertation into tests/test_book_numbers.py")


def test_table_covers_every_params_field() -> None:
    """Every Params leaf has an accessor, and every case's table says something about every field it uses."""
    assert sorted(FIELD.values()) == sorted(leaf_paths()), "tests/_book_access.py FIELD is out of date"
    assert set(FIELD_TYPED.values()) <= set(leaf_paths()), "tests/_book_access.py FIELD names a field that is gone"
    resolved = {spec: resolve_cases(spec) for spec in BOOK}
    for spec, case in CASES:
        p = resolved[spec][case]
        missing = sorted(set(FIELD) - set(BOOK[spec][case]) - unused(p))
        assert not missing, f"{spec}/{case}: no book entry (or NA reason) for {missing}"


@pytest.mark.parametrize(("spec", "case"), CASES, ids=[f"{s}-{c}" for s, c in CASES])
def test_spec_numbers_are_the_books(spec: str, case: str) -> None:
    p = resolve_cases(spec)[case]
    bad = []
    for name, entry in BOOK[spec][case].items():
        if isinstance(entry, NA):
            continue
        got = get(p, name)
        if not _same(entry.value, got):
            note = f" [documented deviation: {entry.dev}]" if entry.dev else ""
            where = ""
            if isinstance(entry.value, (list, tuple)) and len(entry.value) == len(got):
                idx = [i for i, (a, b) in enumerate(zip(entry.value, got)) if not _same(a, b)]
                where = f" (differs at index {idx})"
            bad.append(f"  {spec} / case {case} / {name}: expected {entry.value!r}, got {got!r}{where} "
                       f"-- cites {entry.cite}{note}")
    assert not bad, "spec numbers differ from the dissertation:\n" + "\n".join(bad)


@pytest.mark.parametrize("spec", sorted(BOOK))
def test_default_seed_is_documented(spec: str) -> None:
    """The text gives no draw ('selected randomly'); every spec's seed is 0 (docs/fidelity.md 'Seeds')."""
    assert spec_seed(spec) == 0


# ------------------------------------------- Appendix A against (6.45), (6.46)
# The model (6.45) of Sec. 6.6, typed from the text.
M645 = np.array([[2.2024, 0.0517, 0.0410], [0.0517, 0.0026, 0.0036], [0.0410, 0.0036, 0.0080]])
D645 = np.array([[0.0200, 0.0013, 0.0027], [0.0013, 0.0001, 0.0002], [0.0027, 0.0002, 0.0004]])
K645 = np.diag([0.0, 14.0733, 225.1734])
B645 = np.array([1.0000, 0.0668, 0.1337])
EPS646 = 0.26
HFF_BAR_APPX = np.array([[2352.5, -857.4], [-857.4, 450.7]])  # Appendix A: Hff_bar[2][2]


def _half_unit(printed: float, decimals: int) -> float:
    return 0.5 * 10.0 ** (-decimals) + 1e-12 * abs(printed)


@pytest.mark.parametrize("spec", ["flexible_sine", "flexible_accel"])
def test_appendix_matrices_agree_with_model_6_45(spec: str) -> None:
    """Appendix A's slow/fast matrices are (6.45)'s, to the digits Appendix A prints.

    H = M^-1 (6.45); Ktilde_ff = eps^2 K_ff (Sec. 6.2, (6.46)); A_F = [[0, I], [-H_ff Ktilde_ff, 0]],
    B_F = [0; (H B)_f] (6.7); Vbar_fr1 = (H D)_fr; the slow model g = 1/M_rr, d = D_rr/M_rr.
    Two printed numbers of Appendix A miss (6.45) by more than their last digit; we keep
    Appendix A's numbers and allow those two the gap found (the report lists them).
    """
    for case, p in resolve_cases(spec).items():
        H = np.linalg.inv(M645)
        Kt = EPS646**2 * K645[1:, 1:]
        AF = np.array(get(p, "AF"), dtype=float).reshape(4, 4)
        BF = np.array(get(p, "BF"), dtype=float)
        np.testing.assert_array_equal(AF[:2], [[0, 0, 1, 0], [0, 0, 0, 1]], err_msg=f"{spec}/{case} AF: [0 I] of (6.7)")
        np.testing.assert_array_equal(AF[2:, 2:], np.zeros((2, 2)), err_msg=f"{spec}/{case} AF: no damping in (6.7)")
        np.testing.assert_array_equal(BF[:2], [0.0, 0.0], err_msg=f"{spec}/{case} BF: [0; Bbar_f] of (6.7)")
        low = -H[1:, 1:] @ Kt
        # (printed value, decimals printed in Appendix A, value from (6.45), what)
        checks = [
            (AF[2, 0], 1, low[0, 0], "AF[2][0] = -2238.1"),
            (AF[2, 1], 0, low[0, 1], "AF[2][1] = 13051"),
            (AF[3, 1], 1, low[1, 1], "AF[3][1] = -6860.2"),
            (BF[3], 4, (H @ B645)[2], "BF[3][0] = 14.7183"),
            (get(p, "Bf")[0], 4, (H @ B645)[1], "Bf1_bar[0] = 3.2497"),
            (get(p, "Bf")[1], 4, (H @ B645)[2], "Bf1_bar[1] = 14.7183"),
            (get(p, "Vfr")[0], 3, (H @ D645)[1, 0], "VfrI_bar[0] = -0.042"),
            (get(p, "Vfr")[1], 3, (H @ D645)[2, 0], "VfrI_bar[1] = 0.337"),
            (get(p, "KffT_inv")[0], 4, 1.0 / Kt[0, 0], "Kff_tilda_inv[0][0] = 1.0511"),
            (get(p, "KffT_inv")[3], 4, 1.0 / Kt[1, 1], "Kff_tilda_inv[1][1] = 0.0657"),
            (get(p, "flex_g"), 4, 1.0 / M645[0, 0], "g = 0.4541 = 1/M_rr"),
            (get(p, "flex_d"), 4, D645[0, 0] / M645[0, 0], "0.0091 = D_rr/M_rr"),
        ]
        # Hbar_ff^-1 is printed to 6 decimals and is the inverse of Appendix A's own Hbar_ff,
        # which is (6.45)'s H_ff to its 1 printed decimal.
        Hinv = np.linalg.inv(HFF_BAR_APPX)
        for i in range(4):
            checks.append((get(p, "Hff_inv")[i], 6, Hinv.ravel()[i], f"Hff_bar_inv[{i // 2}][{i % 2}] = inv(Hff_bar)"))
            checks.append((HFF_BAR_APPX.ravel()[i], 1, H[1:, 1:].ravel()[i], f"Hff_bar[{i // 2}][{i % 2}] = (M^-1)_ff"))
        assert get(p, "KffT_inv")[1] == 0.0 and get(p, "KffT_inv")[2] == 0.0
        bad = [f"{what}: printed {v!r}, (6.45) gives {ref:.8g}" for v, d, ref, what in checks
               if abs(v - ref) > _half_unit(v, d)]
        assert not bad, f"{spec}/{case}: " + "; ".join(bad)
        # the two numbers Appendix A prints that miss (6.45) beyond their last digit
        gaps = [
            (AF[3, 0], 4, low[1, 0], 3e-5, "AF[3][0] = 815.7292 vs -H_ff Ktilde_ff = 815.7073"),
            (BF[2], 3, (H @ B645)[1], 2.5e-4, "BF[2][0] = 3.249 vs (M^-1 B)_f = 3.24970 (Bf1_bar has 3.2497)"),
        ]
        for v, d, ref, rel, what in gaps:
            assert abs(v - ref) > _half_unit(v, d), f"{what}: no longer a gap?"
            assert abs(v - ref) <= rel * abs(ref), f"{spec}/{case}: {what}: off by {abs(v - ref):.3g}"
