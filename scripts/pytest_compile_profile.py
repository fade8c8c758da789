"""Where the test suite's time goes: JAX's tracing, lowering and XLA compiling, and CPU time,
per test.

A pytest plugin. Each process (xdist workers included) listens to ``jax.monitoring``'s compile
events and writes its totals per test and per compiled function to
``.pytest_cache/compile-profile/<worker>.json``; the controlling process then prints the suite's
totals, the tests that compile most and the functions that compile most (with how many distinct
programs each one became and in how many tests: a function compiled in many tests with as many
misses is one whose shapes differ from test to test).

    PYTHONPATH=scripts python -m pytest -q -n auto -p pytest_compile_profile --durations=0

Compile figures count only the pytest processes; CPU figures count finished subprocesses too.
"""

from __future__ import annotations

import collections
import json
import os
import resource
import sys
from pathlib import Path

import jax.monitoring
import pytest

#: jax.monitoring duration events, by the name printed for them.
EVENTS = {
    "compile": "/jax/core/compile/backend_compile_duration",
    "trace": "/jax/core/compile/jaxpr_trace_duration",
    "lower": "/jax/core/compile/jaxpr_to_mlir_module_duration",
}
HITS, MISSES = "/jax/compilation_cache/cache_hits", "/jax/compilation_cache/cache_misses"
CPU, CHILDREN = "cpu", "children"  #: CPU seconds of the test's process and of its subprocesses
TOP = 25  #: [-] tests listed

_totals: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
#: Per compiled function: XLA seconds on persistent-cache misses, misses, and the tests.
_functions: dict[str, dict] = {}
_current = ["(outside tests)"]
_last_lookup = [None]  #: the cache event just before the compile that follows it


def _call_site() -> str:
    """The innermost frame of armrl or of a test that led to this compile (``path:line``)."""
    frame = sys._getframe(2)
    while frame is not None:
        path = frame.f_code.co_filename
        if ("/armrl/" in path or "/tests/" in path) and "/jax/" not in path:
            return f"{path.rsplit('/src/', 1)[-1].rsplit('/tests/', 1)[-1]}:{frame.f_lineno}"
        frame = frame.f_back
    return "?"


def _on_duration(event: str, duration: float, fun_name: str = "?", **_: object) -> None:
    if event in EVENTS.values():
        _totals[_current[0]][event] += duration
    if event == EVENTS["compile"]:
        if _last_lookup[0] != HITS:
            name = f"{fun_name} @ {_call_site()}"
            row = _functions.setdefault(name, {"seconds": 0.0, "misses": 0, "tests": []})
            row["seconds"] += duration
            row["misses"] += 1
            if _current[0] not in row["tests"]:
                row["tests"].append(_current[0])
        _last_lookup[0] = None


def _on_event(event: str, **_: object) -> None:
    if event in (HITS, MISSES):
        _totals[_current[0]][event] += 1
        _last_lookup[0] = event


jax.monitoring.register_event_duration_secs_listener(_on_duration)
jax.monitoring.register_event_listener(_on_event)


def _folder(config: pytest.Config) -> Path:
    return Path(config.rootpath) / ".pytest_cache" / "compile-profile"


def pytest_configure(config: pytest.Config) -> None:
    if not hasattr(config, "workerinput"):  # the controlling process: start afresh
        folder = _folder(config)
        folder.mkdir(parents=True, exist_ok=True)
        for old in folder.glob("*.json"):
            old.unlink()


def _cpu_seconds(who: int) -> float:
    usage = resource.getrusage(who)
    return usage.ru_utime + usage.ru_stime


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None):
    _current[0] = item.nodeid
    own, children = _cpu_seconds(resource.RUSAGE_SELF), _cpu_seconds(resource.RUSAGE_CHILDREN)
    yield
    _totals[item.nodeid][CPU] += _cpu_seconds(resource.RUSAGE_SELF) - own
    _totals[item.nodeid][CHILDREN] += _cpu_seconds(resource.RUSAGE_CHILDREN) - children
    _current[0] = "(outside tests)"


def pytest_sessionfinish(session: pytest.Session) -> None:
    worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
    path = _folder(session.config) / f"{worker}.json"
    tests = {test: dict(c) for test, c in _totals.items()}
    path.write_text(json.dumps({"tests": tests, "functions": _functions}))


def pytest_terminal_summary(terminalreporter, config: pytest.Config) -> None:
    merged: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    functions: dict[str, dict] = {}
    for path in _folder(config).glob("*.json"):
        worker = json.loads(path.read_text())
        for test, counts in worker["tests"].items():
            merged[test].update(counts)
        for name, row in worker["functions"].items():
            into = functions.setdefault(name, {"seconds": 0.0, "misses": 0, "tests": set()})
            into["seconds"] += row["seconds"]
            into["misses"] += row["misses"]
            into["tests"].update(row["tests"])
    if not merged:
        return
    write = terminalreporter.write_line
    total = sum(merged.values(), collections.Counter())
    write("compile profile (seconds in the pytest processes):")
    write(
        "  "
        + ", ".join(f"{name} {total[event]:.1f}" for name, event in EVENTS.items())
        + f"; persistent cache hits {total[HITS]:.0f}, misses {total[MISSES]:.0f}"
    )
    ranked = sorted(merged.items(), key=lambda kv: -kv[1][EVENTS["compile"]])[:TOP]
    for test, counts in ranked:
        cells = " ".join(f"{name} {counts[event]:5.1f}" for name, event in EVENTS.items())
        write(f"  {cells}  misses {counts[MISSES]:3.0f}  {test}")
    write(
        f"tests that use the most CPU (seconds: own process, its subprocesses; in all "
        f"{total[CPU]:.0f} and {total[CHILDREN]:.0f}):"
    )
    for test, counts in sorted(merged.items(), key=lambda kv: -kv[1][CPU] - kv[1][CHILDREN])[:TOP]:
        write(f"  {counts[CPU]:6.1f} {counts[CHILDREN]:6.1f}  {test}")
    write("functions that compile most (XLA seconds on cache misses, misses, tests):")
    for name, row in sorted(functions.items(), key=lambda kv: -kv[1]["seconds"])[:TOP]:
        write(f"  {row['seconds']:6.1f} s {row['misses']:4d} {len(row['tests']):4d}  {name}")
