"""The claims of the dissertation, quoted word for word with their sections.

The product must not read the dissertation at run time (it lives outside the
package), so the quotes are stored here; ``tests/test_report.py`` checks
that every quote occurs verbatim in the text.  Each claim names the
experiment that reproduces it and how the report reads it
(:mod:`satexp.report.plan`).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Quote:
    """One passage of the text.

    Attributes
    ----------
    section : str
        Where it stands, e.g. ``"Sec. 3.5"``.
    text : str
        The exact words (a substring of the dissertation's text).
    """

    section: str
    text: str


QUOTES: dict[str, tuple[Quote, ...]] = {
    "3.5": (
        Quote("Sec. 3.5", "From the above simulation, it is clear that the proposed scheme can effectively "
                          "compensate the saturation nonlinearity in a class of nonlinear systems."),
        Quote("Sec. 3.5", "Note also that after some initial time required for NN to learn the unknown saturation "
                          "nonlinearity, the NN saturation compensator effectively prevents the control signal "
                          "from reaching saturation limits."),
    ),
    "4.4": (
        Quote("Sec. 4.4", "From the above simulation, it is clear that the proposed scheme can effectively "
                          "compensate the saturation nonlinearity in a class of nonlinear systems with MIMO, in the "
                          "presence of disturbance and actuator saturation nonlinearity."),
    ),
    "6.6.1": (
        Quote("Sec. 6.6 (after 6.6.2, about both scenarios)",
              "the PD gain is selected specially to keep the flexible link tip tracking error within 10 percent "
              "subject to the saturation constraints; when the NN saturation compensator is imposed, the tracking "
              "error and flexible mode vibration are more than five times improved."),
        Quote("Sec. 6.6", "The advantage of the NN saturation compensator can be compared over the standard PD "
                          "controller."),
    ),
    "6.6.2": (
        Quote("Sec. 6.6 (after 6.6.2, about both scenarios)",
              "the PD gain is selected specially to keep the flexible link tip tracking error within 10 percent "
              "subject to the saturation constraints; when the NN saturation compensator is imposed, the tracking "
              "error and flexible mode vibration are more than five times improved."),
    ),
    "actuators": (
        Quote("Sec. 1.4 (again in Ch. 5)", "The designed intelligent saturation compensator can also apply to other types of control "
                          "input distortion than saturation as long as the actuator output is a bounded, static "
                          "function of the current control input."),
    ),
}
"""Claim id -> the quoted passages (the first is the claim the verdict weighs)."""
