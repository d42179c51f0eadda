"""The one place that maps each block kind to its module: the mirror of ``sx_blocks.c``."""

from __future__ import annotations

from types import ModuleType
from typing import Any

from . import (
    actuators,
    law_brunovsky,
    law_lagrange,
    law_pid,
    plant_flexible,
    plant_flexible_arm,
    plant_pendulum,
    plant_twolink,
)

PLANTS: dict[str, ModuleType] = {"pendulum": plant_pendulum, "twolink": plant_twolink, "flexible": plant_flexible,
                                 "flexible_arm": plant_flexible_arm}
LAWS: dict[str, ModuleType] = {"brunovsky": law_brunovsky, "lagrange": law_lagrange, "pid": law_pid}
ACTUATORS: dict[str, Any] = {"saturation": actuators.Saturation, "deadzone": actuators.Deadzone,
                             "backlash": actuators.Backlash, "rate_limit": actuators.RateLimit,
                             "lock_in_place": actuators.LockInPlace}
