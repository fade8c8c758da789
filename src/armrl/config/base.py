"""What every config model shares: unknown keys and non-finite numbers refused, frozen; the
error a model-level check raises to name its own field."""

from __future__ import annotations

import itertools

from pydantic import BaseModel, ConfigDict


class FieldError(ValueError):
    """A model-level check's failure that names its own field (dotted, below the model)."""

    def __init__(self, field: str, value: object, allowed: str) -> None:
        self.field, self.value, self.allowed = field, value, allowed
        super().__init__(f"{field}: {allowed}")


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


def _check_times(times: list[float]) -> None:
    """Breakpoint times: from >= 0 s, strictly increasing (``ValueError`` naming the pair)."""
    if times[0] < 0:
        raise ValueError(f"times must start at >= 0 s, got {times[0]}")
    for a, b in itertools.pairwise(times):
        if not b > a:
            raise ValueError(f"times must be strictly increasing, got {a} then {b}")


#: [N] largest float32 number: a set point above it becomes inf in the simulator
_FLOAT32_MAX = 3.4028234663852886e38
