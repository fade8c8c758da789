"""A sweep's search space and objective, read from a SPACE.toml and checked before any trial runs.

```toml
[objective]
metric = "median_trials_to_first_success"   # a criteria key, or a dotted path into summary.json
direction = "minimize"                      # or "maximize"; lists of both for a Pareto front
[params]
"learner.alpha" = { low = 1e-3, high = 4e-3, log = true }
"noise_hold" = { choices = [1, 2, 3] }
"learner.hidden" = { low = 16, high = 48, step = 16 }
```

A range whose ``low``, ``high`` (and ``step``) are all integers is an integer parameter, any
other range a float one. Every parameter is a config field: each end of its range and each
choice is applied to the base config and validated before the first trial, so an unknown
field or a value the config refuses fails at once, naming the field.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from armrl import jobs
from armrl.errors import ConfigError

DIRECTIONS = ("minimize", "maximize")


@dataclass(frozen=True)
class Param:
    """One searched config field: a float or int range, or a list of choices."""

    name: str  #: the config field, dotted as for ``--set`` (``learner.alpha``)
    low: float | None = None
    high: float | None = None
    log: bool = False
    step: float | None = None
    choices: tuple[Any, ...] | None = None

    @property
    def is_int(self) -> bool:
        ends = (self.low, self.high) + (() if self.step is None else (self.step,))
        return self.choices is None and all(
            isinstance(v, int) and not isinstance(v, bool) for v in ends
        )

    def suggest(self, trial) -> Any:
        """This parameter's value for an Optuna trial."""
        if self.choices is not None:
            # Optuna stores categorical choices as JSON-able scalars; lists travel as JSON text.
            picked = trial.suggest_categorical(self.name, [_encode(c) for c in self.choices])
            return _decode(picked)
        if self.is_int:
            return trial.suggest_int(
                self.name, self.low, self.high, step=self.step or 1, log=self.log
            )
        return trial.suggest_float(self.name, self.low, self.high, step=self.step, log=self.log)

    def ends(self) -> list[Any]:
        """The values checked against the config before the sweep starts."""
        return list(self.choices) if self.choices is not None else [self.low, self.high]


@dataclass(frozen=True)
class Space:
    """A sweep's objective (one metric, or several for a Pareto front) and its parameters."""

    metrics: tuple[str, ...]
    directions: tuple[str, ...]
    params: tuple[Param, ...]

    @property
    def multi_objective(self) -> bool:
        return len(self.metrics) > 1


def override(name: str, value: Any) -> str:
    """The ``--set`` text that gives config field ``name`` the value ``value``."""
    return f"{name}={toml_value(value)}"


def toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return json.dumps(value)


def _encode(choice: Any) -> Any:
    return json.dumps(choice) if isinstance(choice, (list, dict)) else choice


def _decode(choice: Any) -> Any:
    if isinstance(choice, str) and choice[:1] in "[{":
        return json.loads(choice)
    return choice


def _number(field: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(field, value, "must be a finite number")
    return value


def parse_param(name: str, spec: Any) -> Param:
    field = f"params.{name}"
    if not isinstance(spec, dict):
        raise ConfigError(field, spec, "must be a table: {low, high[, log][, step]} or {choices}")
    unknown = sorted(set(spec) - {"low", "high", "log", "step", "choices"})
    if unknown:
        raise ConfigError(
            f"{field}.{unknown[0]}", spec[unknown[0]], "allowed keys: low, high, log, step, choices"
        )
    if "choices" in spec:
        if set(spec) != {"choices"}:
            raise ConfigError(field, spec, "choices takes no low, high, log or step")
        choices = spec["choices"]
        if not isinstance(choices, list) or not choices:
            raise ConfigError(f"{field}.choices", choices, "must be a non-empty list")
        if len({json.dumps(c, sort_keys=True) for c in choices}) != len(choices):
            raise ConfigError(f"{field}.choices", choices, "must not repeat a value")
        return Param(name, choices=tuple(choices))
    if "low" not in spec or "high" not in spec:
        raise ConfigError(field, spec, "a range needs low and high (or give choices)")
    low = _number(f"{field}.low", spec["low"])
    high = _number(f"{field}.high", spec["high"])
    if low > high:
        raise ConfigError(f"{field}.low", low, f"must be <= high ({high})")
    log = spec.get("log", False)
    if not isinstance(log, bool):
        raise ConfigError(f"{field}.log", log, "must be true or false")
    if log and low <= 0:
        raise ConfigError(f"{field}.low", low, "must be > 0 on a log scale")
    step = spec.get("step")
    if step is not None:
        if _number(f"{field}.step", step) <= 0:
            raise ConfigError(f"{field}.step", step, "must be > 0")
        if log:
            raise ConfigError(f"{field}.step", step, "a log-scale range takes no step")
    return Param(name, low=low, high=high, log=log, step=step)


def parse_space(data: dict[str, Any]) -> Space:
    """A ``Space`` from a parsed SPACE.toml; ``ConfigError`` naming the first bad field."""
    unknown = sorted(set(data) - {"objective", "params"})
    if unknown:
        raise ConfigError(unknown[0], data[unknown[0]], "allowed tables: [objective], [params]")
    objective = data.get("objective")
    if not isinstance(objective, dict):
        raise ConfigError("objective", objective, "the space needs an [objective] table")
    extra = sorted(set(objective) - {"metric", "direction"})
    if extra:
        raise ConfigError(
            f"objective.{extra[0]}", objective[extra[0]], "allowed: metric, direction"
        )
    metrics = objective.get("metric")
    metrics = [metrics] if isinstance(metrics, str) else metrics
    if (
        not isinstance(metrics, list)
        or not metrics
        or not all(isinstance(m, str) and m for m in metrics)
    ):
        raise ConfigError(
            "objective.metric", objective.get("metric"), "a metric name or a non-empty list of them"
        )
    directions = objective.get("direction", "minimize")
    directions = [directions] * len(metrics) if isinstance(directions, str) else directions
    if not isinstance(directions, list) or len(directions) != len(metrics):
        raise ConfigError(
            "objective.direction",
            objective.get("direction"),
            f"one direction per metric ({len(metrics)})",
        )
    for d in directions:
        if d not in DIRECTIONS:
            raise ConfigError("objective.direction", d, "allowed: minimize, maximize")
    params = data.get("params")
    if not isinstance(params, dict) or not params:
        raise ConfigError(
            "params", params, "the space needs a [params] table with at least one parameter"
        )
    return Space(
        tuple(metrics), tuple(directions), tuple(parse_param(k, v) for k, v in params.items())
    )


def load_space(path: str | Path) -> Space:
    from armrl.config import read_toml

    path = Path(path)
    if not path.is_file():
        raise ConfigError("--space", str(path), "file not found")
    return parse_space(read_toml(path, "--space"))


def check_against(space: Space, config_name: str | Path, overrides: list[str]):
    """Apply every parameter's ends (or each choice) to the base config and validate it, and
    check the metrics against the config's family; returns the base config."""
    from armrl.config import load_any

    base = load_any(config_name, overrides)
    for param in space.params:
        if param.name in ("family", "seeds"):
            raise ConfigError(
                f"params.{param.name}", param.name, "is fixed by the config, not searched"
            )
        for value in param.ends():
            try:
                load_any(config_name, [*overrides, override(param.name, value)])
            except ConfigError as exc:
                raise ConfigError(
                    f"params.{param.name}", value, f"the config refuses it ({exc})"
                ) from None
    for metric in space.metrics:
        if "." in metric:
            continue  # a path into summary.json: checked when the first trial ends
        job = jobs.family(base.family)
        if job.criteria is None:
            raise ConfigError(
                "objective.metric",
                metric,
                f"a {base.family} run has no criteria "
                "block: give a dotted path into its summary.json",
            )
        allowed = jobs.resolve(job.criteria)(base)
        if metric not in allowed:
            raise ConfigError(
                "objective.metric",
                metric,
                f"allowed for this config: "
                f"{', '.join(allowed)}, or a dotted path into summary.json",
            )
    return base
