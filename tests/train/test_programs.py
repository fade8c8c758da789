"""Compiled programs kept per setup: built once, bounded, and a second run of a configuration in
one process traces and compiles nothing and gives the same numbers."""

from __future__ import annotations

import json

import jax
import numpy as np
from conftest import FORCE_SHORT

from armrl import cli
from armrl import config as cfg
from armrl.experiments import force as ef
from armrl.train import programs


class Owner:
    """A setup stand-in: any object a program closes over."""


def test_a_program_is_built_once_per_owner_and_name(monkeypatch):
    monkeypatch.setattr(programs, "_programs", programs._Bounded(3))
    built = []

    def build(tag):
        def make():
            built.append(tag)
            return lambda: tag

        return make

    a, b = Owner(), Owner()
    assert programs.program(a, "x", build("ax"))() == "ax"
    assert programs.program(a, "x", build("again"))() == "ax"
    assert programs.program(a, "y", build("ay"))() == "ay"
    assert programs.program(b, "x", build("bx"))() == "bx"
    assert built == ["ax", "ay", "bx"]
    programs.program(a, "x", build("unused"))  # now the most recently used
    programs.program(b, "y", build("by"))  # a fourth: the least recently used (a, y) goes
    assert programs.program(a, "x", build("unused"))() == "ax"
    assert programs.program(a, "y", build("ay2"))() == "ay2"
    assert built == ["ax", "ay", "bx", "by", "ay2"]


def test_memoized_returns_the_same_object_for_the_same_key():
    calls = []

    @programs.memoized(lambda n, scale=1: (n, scale))
    def build(n, scale=1):
        """Docstring kept."""
        calls.append((n, scale))
        return [n * scale]

    first = build(2)
    assert build(2) is first and build(2, scale=1) is first
    assert build(2, scale=3) == [6] and build(3) == [3]
    assert calls == [(2, 1), (2, 3), (3, 1)]
    assert build.__doc__ == "Docstring kept." and build.__wrapped__(2) == [2]
    for n in range(programs.SETUPS_KEPT):  # pushes the first out
        build(10 + n)
    assert build(2) is not first and build(2) == first


def _same_tree(a, b) -> bool:
    leaves_a, tree_a = jax.tree.flatten(a)
    leaves_b, tree_b = jax.tree.flatten(b)
    pairs = zip(leaves_a, leaves_b, strict=True)
    return tree_a == tree_b and all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in pairs)


def test_force_setups_are_shared_only_where_the_setup_is_the_same():
    base = cfg.load(cfg.ForceConfig, "force-td")
    run_only = [
        "seeds=3",
        "simulated_seconds=20",
        "chunk_blocks=7",
        "null_control=false",
        "unseen_stiffness=[50.0]",
        "task.stiffness=[100.0, 300.0]",
    ]
    other_run = cfg.load(cfg.ForceConfig, "force-td", run_only)
    setup = ef.force_setup(base, 100.0)
    assert ef.force_setup(other_run, 100.0) is setup
    # The fields left out of the key are not read: a setup built afresh is the same.
    assert _same_tree(ef.force_setup.__wrapped__(other_run, 100.0), setup)
    assert ef.force_setup(base, 300.0) is not setup
    assert ef.force_setup(base, 100.0, True) is not setup
    for field in ("learner.alpha=0.05", "task.radius=0.05", "max_trials=7", "noise_hold=3"):
        changed = cfg.load(cfg.ForceConfig, "force-td", [field])
        assert ef.force_setup(changed, 100.0) is not setup, field


def test_a_second_run_in_one_process_compiles_nothing_and_gives_the_same_numbers(tmp_path):
    events = []

    def listen(event, duration, **_):
        events.append(event)

    args = ["train", "--config", "force-td", *FORCE_SHORT, "--set", "simulated_seconds=10"]
    summaries = []
    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        for name in ("first", "second"):
            events.clear()
            assert cli.main([*args, "--out", str(tmp_path / name)]) == 0
            summary = json.loads((tmp_path / name / "summary.json").read_text())
            summaries.append(summary["stiffness"])
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)
    assert not [e for e in events if "compile" in e or "trace" in e], set(events)
    for block in summaries:
        for entry in block.values():
            for result in entry.values():
                result.pop("wall_clock_s"), result.pop("blocks_per_s")
    assert summaries[0] == summaries[1]
