"""What the report measures: the claims, their readings, the sweeps behind every table.

Everything the report shows comes from sweeps (:mod:`satexp.runs.sweep`)
over seeds, aggregated by :func:`satexp.runs.report.aggregate` (the numbers
``satexp sweep-report`` prints), and from one stored run per chapter
experiment at the spec's seed (the numbers ``satexp show`` prints).  This
module only *declares* them; :mod:`satexp.report.build` runs them.

The verdict rule (:data:`VERDICT_RULE`) is stated in the report itself.
"""

from __future__ import annotations

from dataclasses import dataclass, field

# ------------------------------------------------------------------ readings


@dataclass(frozen=True)
class Reading:
    """One way of reading a claim: a metric, a comparison and a pass test.

    Attributes
    ----------
    key : str
        Short id, unique within a claim.
    label : str
        What is compared, in words.
    group : str
        ``whole horizon``, ``steady state`` (t >= T/2), ``flexible modes``,
        ``saturation`` or ``gain choice``.
    metric : str
        A metric of :func:`satexp.experiments.metrics.case_metrics`.
    test : str
        ``better``: the NN's 95 % interval lies wholly below the PD's and NN/PD <= :data:`MIN_GAIN`;
        ``five``: PD mean / NN mean >= 5 and the intervals are disjoint;
        ``pd_within``: the PD's upper 95 % bound is <= ``bound``.
    plant : str
        ``text`` (the model the text simulates; counts for the verdict) or
        ``arm`` (the coupled arm (6.45), beyond the text; shown, not counted).
    bound : float
        For ``pd_within``.
    """

    key: str
    label: str
    group: str
    metric: str
    test: str
    plant: str = "text"
    bound: float = 0.0


VERDICT_RULE = (
    "Each reading of a claim is a test on the 95 % intervals of the mean over the seeds: "
    "'NN better' passes when the NN's interval lies wholly below the PD's and its mean is at least 5 % lower "
    "(NN/PD <= 0.95: a difference one would see in the figure); 'five times' passes when "
    "mean(PD)/mean(NN) >= 5 and the intervals are disjoint; 'PD within 10 %' passes when the PD's upper bound "
    "is at most 0.1 rad (10 % of the 1 rad amplitude of both references). Only readings on the model the text "
    "simulates count (the coupled-arm readings are shown beside them). Verdict: **reproduced** when every "
    "counted reading passes, **partly reproduced** when at least one passes, **not reproduced** when none does. "
    "The reason sentence names the readings that pass and those that fail, with the ratio of the means."
)


@dataclass(frozen=True)
class Chapter:
    """One claim section of the report (a chapter's simulation section).

    Attributes
    ----------
    claim : str
        ``"3.5"``, ``"4.4"``, ``"6.6.1"``, ``"6.6.2"`` (keys of :data:`satexp.report.quotes.QUOTES`).
    title : str
    experiment : str
        The shipped experiment that reproduces the section.
    pd, nn : str
        Its PD and NN cases.
    aw_group : str or None
        The antiwindup experiment's case group on the same plant (``pend``, ``arm``, ``flex``), run at this
        experiment's horizon; None where the antiwindup experiment has no such group.
    arm : (str, str) or None
        PD and NN cases on the coupled arm (6.45).
    extra : list of (str, str)
        Other case pairs shown in the figures (label, PD case, NN case).
    readings : tuple of Reading
    figures : str
        The figures of the text the envelope plot stands for.
    gain : dict or None
        The gain study: ``Kv`` (the text's value), ``lam`` (the text's Lambda), ``S``, and which ``lam``
        entries scale (``lam_scale``: indices).
    """

    claim: str
    title: str
    experiment: str
    pd: str
    nn: str
    aw_group: str | None
    arm: tuple[str, str] | None
    readings: tuple[Reading, ...]
    figures: str
    extra: tuple[tuple[str, str, str], ...] = ()
    gain: dict[str, object] | None = None


def _flex_readings() -> tuple[Reading, ...]:
    r: list[Reading] = [
        Reading("e1_rms", "RMS e1, whole horizon: five times", "whole horizon", "e1_rms", "five"),
        Reading("e1_rms_half2", "RMS e1, t >= T/2: five times", "steady state", "e1_rms_half2", "five"),
        Reading("e1_max_half2", "max |e1|, t >= T/2: five times", "steady state", "e1_max_half2", "five"),
        Reading("qf1_rms", "RMS q_f1 (whole horizon): five times", "flexible modes", "qf1_rms", "five"),
        Reading("qf2_rms", "RMS q_f2 (whole horizon): five times", "flexible modes", "qf2_rms", "five"),
        Reading("qf1_max", "max |q_f1| (whole horizon): five times", "flexible modes", "qf1_max", "five"),
        Reading("qf2_max", "max |q_f2| (whole horizon): five times", "flexible modes", "qf2_max", "five"),
        Reading("pd10", "PD within 10 %: max |e1|, t >= T/2 <= 0.1 rad", "gain choice", "e1_max_half2",
                "pd_within", bound=0.1),
    ]
    r += [Reading(f"arm_{x.key}", x.label + " (coupled arm)", x.group, x.metric, x.test, "arm", x.bound)
          for x in r[:4]]
    return tuple(r)


CHAPTERS: tuple[Chapter, ...] = (
    Chapter("3.5", "Ch. 3, Sec. 3.5: the generalized pendulum", "pendulum", "pd", "nn", "pend", None,
            (Reading("e1_rms", "RMS e1, whole horizon: NN better", "whole horizon", "e1_rms", "better"),
             Reading("e1_max", "max |e1|, whole horizon: NN better", "whole horizon", "e1_max", "better"),
             Reading("e1_rms_half2", "RMS e1, t >= T/2: NN better", "steady state", "e1_rms_half2", "better"),
             Reading("e1_max_half2", "max |e1|, t >= T/2: NN better", "steady state", "e1_max_half2", "better"),
             Reading("sat_frac", "time at a limit (fraction of the horizon): NN less", "saturation", "sat_frac",
                     "better")),
            "Figs. 3.2 vs 3.4",
            gain={"Kv": [10.0], "lam": [2.0, 1.0], "lam_scale": [0], "S": 5.0}),
    Chapter("4.4", "Ch. 4, Sec. 4.4: the two-link arm", "twolink", "pd", "nn", "arm", None,
            (Reading("e_rms", "RMS e (both joints), whole horizon: NN better", "whole horizon", "e_rms", "better"),
             Reading("e1_rms", "RMS e_q1, whole horizon: NN better", "whole horizon", "e1_rms", "better"),
             Reading("e2_rms", "RMS e_q2, whole horizon: NN better", "whole horizon", "e2_rms", "better"),
             Reading("e1_rms_half2", "RMS e_q1, t >= T/2: NN better", "steady state", "e1_rms_half2", "better"),
             Reading("e2_rms_half2", "RMS e_q2, t >= T/2: NN better", "steady state", "e2_rms_half2", "better"),
             Reading("sat_frac", "time at a limit (fraction of the horizon): NN less", "saturation", "sat_frac",
                     "better")),
            "Figs. 4.3 vs 4.5",
            gain={"Kv": [500.0, 500.0], "lam": [10.0, 10.0], "lam_scale": [0, 1], "S": 2.0}),
    Chapter("6.6.1", "Ch. 6, Sec. 6.6.1: the flexible link tracking a sinusoid", "flexible_sine", "pd", "nn",
            "flex", ("pd_arm", "nn_arm"), _flex_readings(), "Figs. 6.4 vs 6.7",
            extra=(("Appendix A set", "pd_appendix", "nn_appendix"),),
            gain={"Kv": [12.0], "lam": [1.0, 1.0], "lam_scale": [0], "S": 35.0}),
    Chapter("6.6.2", "Ch. 6, Sec. 6.6.2: the flexible link on an acceleration/deceleration profile",
            "flexible_accel", "pd", "nn", None, ("pd_arm", "nn_arm"), _flex_readings(), "Figs. 6.12 vs 6.15"),
)

AW_SCHEMES = ("none", "vlpi", "vlpi_zero", "conditional", "limited", "tracking_a", "tracking_b",
              "modified_tracking")
"""The antiwindup experiment's PID cases (Sec. 1.2), ``<group>_<scheme>``."""

AW_LABELS = {"none": "PID, no anti-windup", "vlpi": "PID + VLPI (literal reading)",
             "vlpi_zero": "PID + VLPI (integral never pushed past zero)", "conditional": "PID + conditional integration",
             "limited": "PID + limited integrator (Fig. 1.3)", "tracking_a": "PID + tracking (Fig. 1.4a)",
             "tracking_b": "PID + tracking (Fig. 1.4b)", "modified_tracking": "PID + modified tracking (Fig. 1.5)"}

# ------------------------------------------------------------------ actuators
ACT_MODELS: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("sat", "saturation, m = 1 (nominal)", ()),
    ("gain", "saturation, m = 0.5", ()),
    ("gain03", "saturation, m = 0.3", ("actuator.slope=0.3",)),
    ("deadzone", "dead zone", ()),
    ("backlash", "backlash", ()),
    ("rate", "rate limit", ()),
    ("lock", "lock-in-place at 5 s", ()),
)
"""(model key, label, extra --set lines).  ``gain03`` is the actuators experiment's ``gain`` cases with the
slope set to 0.3 (a sweep of its own); the others are its cases ``<plant>-<model>_pd/_nn``."""

ACT_PLANTS = (("pend", "pendulum (Sec. 3.5)"), ("flex", "flexible link (Sec. 6.6.1)"))

MIN_GAIN = 0.95
"""'NN better' needs mean(NN)/mean(PD) <= MIN_GAIN besides disjoint intervals."""

FACTORS = (0.1, 0.25, 0.5, 1.0, 2.0, 4.0)
"""Gain study: multiples of the text's value on each axis."""

FEASIBLE_SAT = 0.05
"""Gain study: a grid point is feasible when no run diverged and the PD's command is at a limit at most this
fraction of the horizon (mean over the seeds)."""


@dataclass(frozen=True)
class SweepDef:
    """One sweep of the report.

    Attributes
    ----------
    key : str
        Its name inside the report (``claim-3.5``, ``aw-3.5``, ``act``, ``gain-3.5-lam`` ...).
    experiment : str
    cases : tuple of str
    grid : tuple of str
        ``--grid`` arguments.
    sets : tuple of str
        ``--set`` arguments (the report's, then the user's).
    seeds : str
        ``main`` (the report's ``--seeds``) or ``gain`` (``--gain-seeds``).
    record : str
        ``summary`` (e1 traces for the envelopes) or ``none``.
    """

    key: str
    experiment: str
    cases: tuple[str, ...]
    grid: tuple[str, ...] = ()
    sets: tuple[str, ...] = ()
    seeds: str = "main"
    record: str = "summary"
    meta: dict[str, object] = field(default_factory=dict, compare=False, hash=False)


def _num(x: float) -> float:
    return float(f"{x:.12g}")  # 10 * 0.1 -> 1.0, not 1.0000000000000002


def _vec(v: list[float]) -> str:
    return "[" + ",".join(repr(_num(x)) for x in v) + "]"


def gain_axes(ch: Chapter) -> dict[str, list[tuple[float, str]]]:
    """The gain study's axes: ``{"Kv": [(factor, value string)], "lam": [...], "S": [...]}``."""
    g = ch.gain or {}
    kv: list[float] = list(g["Kv"])  # type: ignore[call-overload]
    lam: list[float] = list(g["lam"])  # type: ignore[call-overload]
    idx: list[int] = list(g["lam_scale"])  # type: ignore[call-overload]
    s = float(g["S"])  # type: ignore[arg-type]
    out: dict[str, list[tuple[float, str]]] = {"Kv": [], "lam": [], "S": []}
    for f in FACTORS:
        out["Kv"].append((f, _vec([k * f for k in kv])))
        out["lam"].append((f, _vec([lv * f if i in idx else lv for i, lv in enumerate(lam)])))
        out["S"].append((f, repr(_num(s * f))))
    return out


def sweeps(t_final: dict[str, float], user_sets: tuple[str, ...], gain_study: bool = True) -> list[SweepDef]:
    """Every sweep of the report, in the order they run.

    Parameters
    ----------
    t_final : dict of str to float
        Each chapter experiment's horizon (resolved with the user's ``--set``), given to its antiwindup sweep.
    user_sets : tuple of str
        The user's ``--set`` lines, applied last to every sweep.
    gain_study : bool
    """
    out: list[SweepDef] = []
    for ch in CHAPTERS:
        cases = [ch.pd, ch.nn] + (list(ch.arm) if ch.arm else []) + [c for _, a, b in ch.extra for c in (a, b)]
        out.append(SweepDef(f"claim-{ch.claim}", ch.experiment, tuple(cases), (), user_sets))
        if ch.aw_group and ch.experiment in t_final:  # a chapter left out of the report has no horizon here
            aw = tuple(f"{ch.aw_group}_{s}" for s in ("pd", "nn", *AW_SCHEMES))
            out.append(SweepDef(f"aw-{ch.claim}", "antiwindup", aw, (),
                                (f"t_final={t_final[ch.experiment]!r}",) + user_sets))
    act = tuple(f"{p}-{m}_{c}" for p, _ in ACT_PLANTS for m, _, extra in ACT_MODELS if not extra for c in ("pd", "nn"))
    out.append(SweepDef("act", "actuators", act, (), user_sets))
    for m, _, extra in ACT_MODELS:
        if extra:
            out.append(SweepDef(f"act-{m}", "actuators", tuple(f"{p}-gain_{c}" for p, _ in ACT_PLANTS
                                                              for c in ("pd", "nn")), (), extra + user_sets))
    if gain_study:
        for ch in CHAPTERS:
            if not ch.gain:
                continue
            ax = gain_axes(ch)
            kv = "controller.Kv=" + ",".join(v for _, v in ax["Kv"])
            lam = "controller.lam=" + ",".join(v for _, v in ax["lam"])
            s = "nn.S=" + ",".join(v for _, v in ax["S"])
            out.append(SweepDef(f"gain-{ch.claim}-lam", ch.experiment, (ch.pd, ch.nn), (kv, lam), user_sets,
                                "gain", "none"))
            out.append(SweepDef(f"gain-{ch.claim}-S", ch.experiment, (ch.nn,), (kv, s), user_sets, "gain", "none"))
    return out
