"""Set-point profiles (steps, ramp, sine, csv rows) and the csv reading they and the
trajectory tables share."""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field, model_validator

from armrl.config.base import _check_times, _Model


class _Breakpoints(_Model):
    times: list[float] = Field(min_length=1, description="[s] breakpoints, increasing, from 0")
    values: list[float] = Field(min_length=1, description="the value from each breakpoint on")

    @model_validator(mode="after")
    def _check_breakpoints(self):
        if len(self.times) != len(self.values):
            raise ValueError(
                f"times and values differ in length ({len(self.times)} and {len(self.values)})"
            )
        _check_times(self.times)
        return self


class StepsProfile(_Breakpoints):
    """Held levels: ``values[i]`` from ``times[i]`` to the next breakpoint."""

    kind: Literal["steps"] = "steps"


class RampProfile(_Breakpoints):
    """Linear between breakpoints, held past the ends."""

    kind: Literal["ramp"] = "ramp"
    times: list[float] = Field(min_length=2, description="[s] breakpoints, increasing, from 0")
    values: list[float] = Field(min_length=2, description="the value at each breakpoint")


class SineProfile(_Model):
    """offset + amplitude sin(2 pi frequency t + phase)."""

    kind: Literal["sine"] = "sine"
    offset: float = Field(description="the mean value")
    amplitude: float = Field(ge=0, description="the sine's amplitude")
    frequency: float = Field(ge=0, le=500, description="[Hz] (at most half the 1 kHz rate)")
    phase: float = Field(0.0, description="[rad]")


class CsvProfile(_Breakpoints):
    """``t, value`` rows of a file (a header line is allowed), linearly interpolated. The file
    is read once, when the config loads; the run's saved config holds its rows."""

    kind: Literal["csv"] = "csv"
    file: str = Field(description="a csv of t [s], value rows (relative to the working folder)")
    times: list[float] = Field(min_length=2, description="[s] read from the file")
    values: list[float] = Field(min_length=2, description="read from the file")

    @model_validator(mode="before")
    @classmethod
    def _read_file(cls, data: Any) -> Any:
        if isinstance(data, dict) and "file" in data and "times" not in data:
            times, values = read_profile_csv(str(data["file"]))
            data = {**data, "times": times, "values": values}
        return data


ProfileConfig = Annotated[
    StepsProfile | RampProfile | SineProfile | CsvProfile, Field(discriminator="kind")
]
ProfileField = float | ProfileConfig  #: a set point: a number, or a profile over time


def read_profile_csv(file: str) -> tuple[list[float], list[float]]:
    """The ``t, value`` rows of ``file``: at least two, finite, times strictly increasing."""
    times, rows = read_csv_rows(file, min_rows=2, columns=1)
    return times, [r[0] for r in rows]


def read_csv_rows(
    file: str, min_rows: int, columns: int | None = None
) -> tuple[list[float], list[list[float]]]:
    """The ``t, v1[, v2 ...]`` rows of ``file`` (a header line is allowed): at least
    ``min_rows``, every value finite, times strictly increasing, the same number of columns."""
    import csv

    try:
        with open(file, newline="") as handle:
            rows = [r for r in csv.reader(handle) if r and any(c.strip() for c in r)]
    except OSError as exc:
        raise ValueError(f"cannot read {file!r}: {exc.strerror}") from None
    if rows and not _numeric(rows[0][0]):
        rows = rows[1:]  # a header line
    width = (columns or len(rows[0]) - 1) if rows else 1
    times, values = [], []
    for number, row in enumerate(rows, start=1):
        cells = [c for c in row if c.strip()]
        if len(cells) != width + 1 or not all(_numeric(c) for c in cells):
            raise ValueError(
                f"{file!r} row {number}: expected {width + 1} numbers (t and {width} values), "
                f"got {row}"
            )
        numbers = [float(c) for c in cells]
        if not all(math.isfinite(x) for x in numbers):
            raise ValueError(f"{file!r} row {number}: non-finite value in {row}")
        if times and not numbers[0] > times[-1]:
            raise ValueError(
                f"{file!r} row {number}: times must be strictly increasing, got {times[-1]} "
                f"then {numbers[0]}"
            )
        times.append(numbers[0])
        values.append(numbers[1:])
    if len(times) < min_rows:
        raise ValueError(f"{file!r} has {len(times)} data rows; at least {min_rows} are needed")
    return times, values


def _numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def profile_range(spec: float | BaseModel) -> tuple[float, float]:
    """The lowest and highest value a set point takes."""
    if isinstance(spec, (int, float)):
        return float(spec), float(spec)
    if isinstance(spec, SineProfile):
        return spec.offset - spec.amplitude, spec.offset + spec.amplitude
    return min(spec.values), max(spec.values)


def set_point(spec: float | BaseModel):
    """What a task takes for a set point: a number stays a number (the constant task, compiled
    without a profile lookup); a profile config becomes its ``Profile``."""
    return float(spec) if isinstance(spec, (int, float)) else profile_of(spec)


def profile_of(spec: float | BaseModel):
    """The ``armrl.tasks.profile.Profile`` of a set point."""
    from armrl.tasks import profile

    if isinstance(spec, (int, float)):
        return profile.constant(spec)
    if isinstance(spec, SineProfile):
        return profile.sine(spec.offset, spec.amplitude, spec.frequency, spec.phase)
    if isinstance(spec, StepsProfile):
        return profile.steps(spec.times, spec.values)
    return profile.ramp(spec.times, spec.values)
