"""FMI 2.0 co-simulation FMUs of the C core (``satexp fmu``), Ch. 5 today.

See :mod:`satexp.fmu.generate` and docs/fmu.md.
"""

from __future__ import annotations

from .generate import PARTS, Case, build_fmu, c_sources, case_inputs, fmi_headers

__all__ = ["PARTS", "Case", "build_fmu", "c_sources", "case_inputs", "fmi_headers"]
