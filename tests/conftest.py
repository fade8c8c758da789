"""Shared test helpers. `make test` runs the suite in float32 on every core and, beside it in a
process of its own, the precision tests again with JAX_ENABLE_X64=1."""

from __future__ import annotations

import os
from pathlib import Path

import jax
import numpy as np
import pytest

import armrl  # noqa: F401  (sets armrl's XLA option before any test computes)

# Compiled programs are shared between the suite's worker processes and its two passes: many
# tests compile the same learner steps, and compiling is most of the suite's time.
CACHE = Path(__file__).resolve().parents[1] / ".pytest_cache" / "jax"
MIN_COMPILE_SECONDS = 0.2  #: [s] programs compiled faster than this are not cached
jax.config.update("jax_compilation_cache_dir", str(CACHE))
jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECONDS)


def cached_env(**extra: str) -> dict[str, str]:
    """``os.environ`` and ``extra`` for a subprocess that runs JAX, with the suite's compilation
    cache: it loads the programs the suite has compiled instead of compiling them again."""
    return {
        **os.environ,
        "JAX_COMPILATION_CACHE_DIR": str(CACHE),
        "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": str(MIN_COMPILE_SECONDS),
        **extra,
    }


def assert_the_frames_follow_the_arm(env) -> None:
    """``env`` (a force env made with ``render_mode="rgb_array"``): its 320 x 320 RGB frames
    change as five blocks of zero action move the arm."""
    env.reset(seed=0)
    first = env.render()
    for _ in range(5):
        env.step(np.zeros(env.action_space.shape, np.float32))
    later = env.render()
    assert first.shape == later.shape == (320, 320, 3) and first.dtype == np.uint8
    assert np.any(first != later)


def strip_timings(summary):
    """A summary without its wall-clock figures (they differ between any two runs)."""
    if isinstance(summary, dict):
        return {
            k: strip_timings(v)
            for k, v in summary.items()
            if k not in ("wall_clock_s", "blocks_per_s", "environment")
        }
    return summary


def assert_a_killed_run_resumes(tmp_path, args, checkpoint: str, units: int, seeds=(0, 1)):
    """`armrl *args` run to its end here (``clean``), and again in a process killed by a real
    SIGKILL once its checkpoint ``checkpoints/<checkpoint>`` exists (before its last of
    ``units`` units), then resumed: the resumed run's summary (timings aside) and every seed's
    policy bytes at k = 100 N/m are the clean run's."""
    import json
    import signal
    import subprocess
    import sys
    import time

    from armrl import cli
    from armrl.runs import checkpoint_meta

    clean = tmp_path / "clean"
    assert cli.main([*args, "--out", str(clean)]) == 0
    victim = tmp_path / "killed"
    ckpt = victim / "checkpoints" / checkpoint
    proc = subprocess.Popen(
        [sys.executable, "-m", "armrl.cli", *args, "--out", str(victim)],
        env=cached_env(PYTHONUNBUFFERED="1"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 180
    while not ckpt.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert 0 < checkpoint_meta(ckpt)["done"] < units, "killed after the last chunk"
    assert not (victim / "summary.json").exists()
    assert cli.main(["train", "--resume", str(victim)]) == 0
    a, b = (json.loads((d / "summary.json").read_text()) for d in (victim, clean))
    assert strip_timings(a) == strip_timings(b)
    for seed in seeds:
        name = f"policies/k100/seed{seed}.policy"
        assert (victim / name).read_bytes() == (clean / name).read_bytes()


X64 = bool(jax.config.jax_enable_x64)

#: The compiled shape of a short force run (with ``simulated_seconds`` a multiple of 5 s):
#: chunks of 500 blocks, 100 recorded trials. The compiled programs depend on these (and on the
#: seed count), so every test that trains this way compiles its learner once for the suite.
FORCE_SHAPE = ["--set", "chunk_blocks=500", "--set", "max_trials=100"]
#: The suite's short force-td run: ``FORCE_SHAPE`` on 2 seeds, no null control, no unseen surface.
FORCE_SHORT = [
    "--set", "seeds=2",
    *FORCE_SHAPE,
    "--set", "null_control=false",
    "--set", "unseen_stiffness=[]",
]  # fmt: skip

#: Relative tolerance for comparing against an independent float64 computation.
RTOL = 1e-10 if X64 else 2e-4  # float32: eps 1.2e-7, amplified by cancellation


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261212)


def random_states(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint angles in (-pi, pi), rates in (-3, 3) rad/s, torques in (-10, 10) N·m."""
    q = rng.uniform(-np.pi, np.pi, (n, 2))
    dq = rng.uniform(-3.0, 3.0, (n, 2))
    tau = rng.uniform(-10.0, 10.0, (n, 2))
    return q, dq, tau


#: Test modules whose subject is numerical precision throughout (closed forms, independent
#: implementations); `make test` runs them again in float64. In other modules the tests of that
#: kind carry ``@pytest.mark.precision`` themselves (learners' updates against hand computations,
#: the plants' closed forms, policies against the engine), and the rest (bad input, non-finite
#: steps, shapes, determinism) run in float32 only.
PRECISION_MODULES = (
    "tests/test_dynamics.py",
    "tests/test_integrators.py",
    "tests/test_surfaces.py",
    "tests/test_trig.py",
    "tests/learners/test_ilc.py",
    "tests/controllers/test_computed_torque.py",
    "tests/mujoco/test_mujoco_model.py",
)


#: Modules holding the suite's longest tests (20-50 s each: sweeps, the report, the tutorial,
#: training runs through the CLI). They run first, so that the workers finish on short tests
#: instead of one worker running a long one while the others wait.
LONG_MODULES = (
    "tests/test_report.py",
    "tests/test_tutorial.py",
    "tests/tune/test_sweep.py",
    "tests/test_baselines.py",
    "tests/tasks/test_trajectory_tracking.py",
    "tests/train/test_sac_force.py",
    "tests/test_experiments_sac.py",
    "tests/train/test_ppo_force.py",
    "tests/test_policy.py",
    "tests/test_cli_errors.py",
    "tests/tasks/test_profile.py",
    "tests/test_experiments_learners.py",
    "tests/test_experiments_ppo.py",
    "tests/tasks/test_trajectory.py",
    "tests/test_checkpoints.py",
    "tests/test_readme.py",
    "tests/mujoco/test_mujoco_env.py",
    "tests/envs/test_vector_modes.py",
)


def _in(path: str, modules) -> bool:
    return any(f"/{module}" in path or path.endswith(module) for module in modules)


def _rank(item: pytest.Item) -> int:
    """The module's place in ``LONG_MODULES``, the others after them."""
    path = item.path.as_posix()
    return next((i for i, m in enumerate(LONG_MODULES) if path.endswith(m)), len(LONG_MODULES))


#: The suite compiles with LLVM's optimisation off: compiling is most of its time, and a test's
#: subject is what a program computes, not how fast its machine code runs (measured on a fresh
#: compilation cache: tests/test_report.py 89.5 -> 56.6 s of CPU, tests/realtime/
#: test_realtime_policy.py with tests/test_experiments_learners.py 155.6 -> 123.5 s). Both sides
#: of every comparison in one test run are compiled alike. The slow pass (``-m slow``: the
#: presets' documented numbers) keeps XLA's default, as do the benchmarks and every armrl command.
FAST_COMPILE = "--xla_backend_optimization_level=0"


def pytest_configure(config):
    """``FAST_COMPILE`` into ``XLA_FLAGS`` (read at JAX's first computation, which no import
    has made yet; subprocesses inherit it) when the run leaves the slow tests out (``-m 'not
    slow'``, the default)."""
    if "not slow" in (config.option.markexpr or ""):
        flags = os.environ.get("XLA_FLAGS", "")
        if FAST_COMPILE not in flags:
            os.environ["XLA_FLAGS"] = f"{flags} {FAST_COMPILE}".strip()


def pytest_collection_modifyitems(config, items):
    for item in items:
        if _in(item.path.as_posix(), PRECISION_MODULES):
            item.add_marker(pytest.mark.precision)
    items.sort(key=_rank)  # stable: collection order within a module and among the rest


def perturbed_actor(actor, seed: int):
    """A TD actor with its weights moved at random, so that it outputs something (a fresh one
    outputs zero) and still holds contact for a while."""
    keys = jax.random.split(jax.random.key(seed + 100), 2 * len(actor))
    return tuple(
        (
            w + 0.3 * jax.random.normal(keys[2 * i], w.shape),
            b + 0.02 * jax.random.normal(keys[2 * i + 1], b.shape),
        )
        for i, (w, b) in enumerate(actor)
    )


#: The cheapest job that writes a whole run folder: a 50 ms ``armrl simulate``.
SIMULATE = ["--set", "task.duration=0.05"]


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file of a run folder and its bytes (the writer's lock file aside): a refused
    command must leave this unchanged."""
    from armrl import jobs

    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name != jobs.LOCK
    }
