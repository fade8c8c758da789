"""What every config model shares: unknown keys refused, frozen; every number one the float32
simulator can hold, and no boolean for a number; the error a model-level check raises to name
its own field."""

from __future__ import annotations

import itertools
import typing
from collections.abc import Iterator
from functools import cache

import numpy as np
from pydantic import BaseModel, ConfigDict, model_validator

#: largest finite float32 number: a value above it becomes inf in the simulator
FLOAT32_MAX = 3.4028234663852886e38
#: smallest normal float32 number: a nonzero value below it becomes 0 or loses its digits
FLOAT32_TINY = 1.1754943508222875e-38


class FieldError(ValueError):
    """A model-level check's failure that names its own field (dotted, below the model)."""

    def __init__(self, field: str, value: object, allowed: str) -> None:
        self.field, self.value, self.allowed = field, value, allowed
        super().__init__(f"{field}: {allowed}")


def _floats(value: object, path: str) -> Iterator[tuple[str, float]]:
    """The floats of a field's value (in its lists and tuples too), with their dotted paths."""
    if isinstance(value, float):
        yield path, value
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            yield from _floats(item, f"{path}.{i}")


def _has_bool(value: object) -> bool:
    if isinstance(value, (list, tuple)):
        return any(_has_bool(v) for v in value)
    return isinstance(value, bool)


@cache
def _takes_bool(annotation: object) -> bool:
    """Whether a field's type admits a boolean anywhere in it."""
    return annotation is bool or any(_takes_bool(a) for a in typing.get_args(annotation))


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)

    @model_validator(mode="before")
    @classmethod
    def _no_bool_for_a_number(cls, data: object) -> object:
        """``true`` is no number: pydantic would take it as 1 for an int or float field."""
        if isinstance(data, dict):
            for name, value in data.items():
                field = cls.model_fields.get(name)
                if field is not None and _has_bool(value) and not _takes_bool(field.annotation):
                    raise FieldError(name, value, "a boolean is not a number")
        return data

    @model_validator(mode="after")
    def _float32_numbers(self):
        """Every float of the model is 0 or a normal float32 number (its magnitude in
        [FLOAT32_TINY, FLOAT32_MAX]): the simulator computes in float32, where a larger value
        is inf and a smaller nonzero one is flushed towards 0. Fields whose units are converted
        (deg -> rad, cm/s -> m/s) carry physical bounds far inside this range."""
        for name in type(self).model_fields:
            for path, x in _floats(getattr(self, name), name):
                if not (x == 0 or FLOAT32_TINY <= abs(x) <= FLOAT32_MAX):
                    raise FieldError(
                        path,
                        x,
                        f"must be 0 or of magnitude {FLOAT32_TINY:.7g} to "
                        f"{FLOAT32_MAX:.7g} (float32, the simulator's numbers)",
                    )
        return self


def _check_times(times: list[float]) -> None:
    """Breakpoint times: from >= 0 s, strictly increasing, in float32 too (``ValueError``
    naming the pair)."""
    if times[0] < 0:
        raise ValueError(f"times must start at >= 0 s, got {times[0]}")
    for a, b in itertools.pairwise(times):
        if not (b > a and np.float32(b) > np.float32(a)):
            raise ValueError(f"times must be strictly increasing, got {a} then {b}")
