"""One exception type for bad input, carrying the field, the value and what is allowed."""

from __future__ import annotations

import math
from collections.abc import Mapping


class ConfigError(ValueError):
    """Bad user input. ``str()`` is a one-line message naming the field, value and the rule."""

    def __init__(self, field: str, value: object, allowed: str) -> None:
        self.field, self.value, self.allowed = field, value, allowed
        super().__init__(f"{field}: got {value!r}; {allowed}")


def require_finite(field: str, value: float) -> float:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise ConfigError(field, value, "must be a finite number")
    return float(value)


def require_positive(field: str, value: float) -> float:
    if require_finite(field, value) <= 0:
        raise ConfigError(field, value, "must be > 0")
    return float(value)


def require_nonnegative(field: str, value: float, allow_inf: bool = False) -> float:
    if allow_inf and value == math.inf:
        return math.inf
    if require_finite(field, value) < 0:
        raise ConfigError(field, value, "must be >= 0")
    return float(value)


def check_fields(prefix: str, values: Mapping[str, float], rules: Mapping[str, str]) -> None:
    """Apply ``rules`` ("positive", "nonnegative", "nonnegative_or_inf") to named values."""
    for name, rule in rules.items():
        field = f"{prefix}.{name}" if prefix else name
        if rule == "positive":
            require_positive(field, values[name])
        elif rule == "nonnegative":
            require_nonnegative(field, values[name])
        elif rule == "nonnegative_or_inf":
            require_nonnegative(field, values[name], allow_inf=True)
        else:
            raise ValueError(f"unknown rule {rule!r}")
