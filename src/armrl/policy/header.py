"""Header fields shared by every policy kind: the arm as JSON (an unlimited torque, inf, is
written as null, since JSON has no infinity)."""

from __future__ import annotations

import math
from typing import Any

from armrl.sim.dynamics import ArmParams


def arm_to_json(arm: ArmParams) -> dict[str, Any]:
    return {k: None if v == math.inf else float(v) for k, v in arm._asdict().items()}


def arm_from_json(fields: dict[str, Any]) -> ArmParams:
    return ArmParams(**{k: math.inf if v is None else v for k, v in fields.items()})
