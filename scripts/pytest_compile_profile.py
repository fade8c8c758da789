"""Where the test suite's time goes: JAX's tracing, lowering and XLA compiling, per test.

A pytest plugin. Each process (xdist workers included) listens to ``jax.monitoring``'s compile
events and writes its totals per test to ``.pytest_cache/compile-profile/<worker>.json``; the
controlling process then prints the suite's totals and the tests that compile most.

    PYTHONPATH=scripts python -m pytest -q -n auto -p pytest_compile_profile --durations=0

Counts only what the pytest processes compile, not the subprocesses some tests start.
"""

from __future__ import annotations

import collections
import json
import os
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
TOP = 25  #: [-] tests listed

_totals: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
_current = ["(outside tests)"]


def _on_duration(event: str, duration: float, **_: object) -> None:
    if event in EVENTS.values():
        _totals[_current[0]][event] += duration


def _on_event(event: str, **_: object) -> None:
    if event in (HITS, MISSES):
        _totals[_current[0]][event] += 1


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


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None):
    _current[0] = item.nodeid
    yield
    _current[0] = "(outside tests)"


def pytest_sessionfinish(session: pytest.Session) -> None:
    worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
    path = _folder(session.config) / f"{worker}.json"
    path.write_text(json.dumps({test: dict(c) for test, c in _totals.items()}))


def pytest_terminal_summary(terminalreporter, config: pytest.Config) -> None:
    merged: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    for path in _folder(config).glob("*.json"):
        for test, counts in json.loads(path.read_text()).items():
            merged[test].update(counts)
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
