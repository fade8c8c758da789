"""`armrl baseline {sac,ppo}`: Stable-Baselines3 agents on armrl's Gymnasium envs, over seeds.

Each seed trains with SB3's defaults on one core (``torch.set_num_threads(1)``) for a fixed
budget (env steps and wall-clock, whichever ends first), recording every episode with the same
metrics as `armrl force-tracking` (summary.json: per seed, lists over trials), then runs one
deterministic episode and scores it with the force task's success criteria:
a 10 s trial with mean |F - Fd| <= 0.1 N and mean |V - Vd| <= 0.5 cm/s (force tracking), or the
RMS error ratio to the controller alone (tracking). Needs ``pip install 'armrl[baselines]'``.

The run folder: ``baseline.json`` (the command's settings) first, ``seeds/<seed>.json`` as each
seed ends, ``summary.json`` last. The same command on a folder without a summary (a run killed)
keeps the seeds that ended and trains the rest (a seed cut short starts again: SB3's state is not
checkpointed); any other command there, or a finished run, exits 2.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from armrl.errors import ConfigError

ALGORITHMS = ("sac", "ppo")
ENVS = {
    "force-tracking": "armrl/ForceTracking-v0",
    "one-link": "armrl/OneLinkTracking-v0",
    "two-link": "armrl/TwoLinkTracking-v0",
}


def _require_sb3():
    try:
        import stable_baselines3
        import torch
    except ImportError as exc:
        raise ConfigError(
            "baseline",
            "stable-baselines3",
            "is not installed: pip install 'armrl[baselines]' (torch==2.13.0, the CPU build)",
        ) from exc
    return stable_baselines3, torch


def _episode_row(env_name: str, period: float, infos: list[dict], length: int) -> dict:
    if env_name == "force-tracking":
        e_force = float(np.mean([i["abs_force_error"] for i in infos]))
        e_speed = float(np.mean([i["abs_speed_error"] for i in infos]))
        contact = float(np.mean([i["contact"] for i in infos]))
        return {
            "survival_s": length * period,
            "mean_abs_force_error_N": e_force,
            "mean_abs_velocity_error_cm_s": e_speed,
            "contact_fraction": contact,
        }
    keys = sorted(k for k in infos[0] if k.startswith("rms_error_deg"))
    return {k: float(np.sqrt(np.mean([i[k] ** 2 for i in infos]))) for k in keys}


def success(env_name: str, row: dict, full_blocks: int, length: int) -> bool:
    """The force task's success criterion (a full 10 s trial within 0.1 N and 0.5 cm/s)."""
    if env_name != "force-tracking":
        return False
    from armrl.tasks.force_tracking import SUCCESS

    return length >= full_blocks and bool(
        SUCCESS.within(row["mean_abs_force_error_N"], row["mean_abs_velocity_error_cm_s"])
    )


def run_episode(env, policy) -> tuple[list[dict], int, float]:
    obs, _ = env.reset(seed=0)
    infos, total = [], 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        infos.append(info)
        total += reward
        if terminated or truncated:
            return infos, len(infos), total


def train_seed(
    algo: str,
    env_name: str,
    seed: int,
    steps: int,
    minutes: float,
    env_kwargs: dict[str, Any],
    stop_at_success: bool = False,
) -> dict:
    """Train one seed; return its summary row (lists over training episodes, then ``final``).
    ``stop_at_success``: stop at the end of the first successful episode (benchmarks)."""
    import gymnasium

    import armrl.envs  # noqa: F401  (registers the ids)

    sb3, torch = _require_sb3()
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import Logger

    torch.set_num_threads(1)
    env = gymnasium.make(ENVS[env_name], **env_kwargs)
    func = env.unwrapped.func_env
    period = func.period_steps * 1e-3
    full = func.episode_blocks
    rows: list[dict] = []
    record = {"first_success_trial": None, "env_steps_to_first_success": None}
    episode: list[dict] = []
    deadline = time.perf_counter() + 60.0 * minutes

    class Recorder(BaseCallback):
        def _on_step(self) -> bool:
            info = self.locals["infos"][0]
            episode.append(info)
            if self.locals["dones"][0]:
                row = _episode_row(env_name, period, episode, len(episode))
                if record["first_success_trial"] is None and success(
                    env_name, row, full, len(episode)
                ):
                    record["first_success_trial"] = len(rows)
                    record["env_steps_to_first_success"] = int(self.num_timesteps)
                rows.append(row)
                episode.clear()
                if stop_at_success and record["first_success_trial"] is not None:
                    return False
            return time.perf_counter() < deadline

    model_cls = {"sac": sb3.SAC, "ppo": sb3.PPO}[algo]
    model = model_cls("MlpPolicy", env, seed=seed, verbose=0, device="cpu")
    # SB3's default logger makes an empty tempdir/SB3-<date> folder per run; the summary is the log.
    model.set_logger(Logger(folder=None, output_formats=[]))
    started = time.perf_counter()
    model.learn(total_timesteps=steps, callback=Recorder())
    wall = time.perf_counter() - started
    infos, length, _ = run_episode(env, lambda o: model.predict(o, deterministic=True)[0])
    final = _episode_row(env_name, period, infos, length)
    if env_name == "force-tracking":
        final["success"] = success(env_name, final, full, length)
    summary = {
        key: [r[key] for r in rows] for key in (rows[0] if rows else final) if key != "success"
    }
    first_steps = record["env_steps_to_first_success"]
    summary.update(
        first_success_trial=record["first_success_trial"],
        env_steps_to_first_success=first_steps,
        simulated_s_to_first_success=None if first_steps is None else first_steps * period,
        env_steps=int(model.num_timesteps),
        simulated_s=int(model.num_timesteps) * period,
        wall_clock_s=wall,
        env_steps_per_s=int(model.num_timesteps) / wall if wall > 0 else math.nan,
        final=final,
    )
    env.close()
    return summary


SETTINGS = "baseline.json"  #: the run's settings, written before its first seed
SEEDS = "seeds"  #: a finished seed's row as ``seeds/<seed>.json``, written when it ends


def run_baseline(
    algo: str,
    out: Path,
    env_name: str = "force-tracking",
    seeds: int = 5,
    steps: int = 100_000,
    minutes: float = 20.0,
    env_kwargs: dict[str, Any] | None = None,
    progress: bool = True,
    first_seed: int = 0,
) -> dict[str, Path]:
    """Train ``algo`` on ``env_name`` for seeds first_seed..first_seed + seeds - 1 (one at a
    time, each its own budget); write summary.json and a figure."""

    if algo not in ALGORITHMS:
        raise ConfigError("algorithm", algo, f"allowed: {', '.join(ALGORITHMS)}")
    if env_name not in ENVS:
        raise ConfigError("--env", env_name, f"allowed: {', '.join(ENVS)}")
    if not 1 <= seeds <= 1000:
        raise ConfigError("--seeds", seeds, "must be between 1 and 1000")
    if not 0 <= first_seed <= 1_000_000:
        raise ConfigError("--first-seed", first_seed, "must be between 0 and 1000000")
    if steps < 1:
        raise ConfigError("--steps", steps, "must be >= 1")
    if not (minutes > 0 and math.isfinite(minutes)):
        raise ConfigError("--minutes", minutes, "must be a finite number > 0")
    env_kwargs = dict(env_kwargs or {})
    from armrl.jobs import claimed_new

    settings = {
        "algorithm": algo,
        "env": env_name,
        "env_kwargs": env_kwargs,
        "env_steps": steps,
        "minutes_per_seed": minutes,
        "seeds": list(range(first_seed, first_seed + seeds)),
    }
    with claimed_new(Path(out), same_run=lambda o: _unfinished(o, settings), written=(SETTINGS,)):
        return _train_and_write(Path(out), settings, progress)


def _unfinished(out: Path, settings: dict) -> bool:
    """Whether ``out`` holds an unfinished run of these same settings (the same command,
    killed): it then goes on, keeping the seeds that ended."""
    try:
        held = json.loads((out / SETTINGS).read_text())
    except (OSError, ValueError):
        return False
    same = held == json.loads(json.dumps(settings))
    return same and not (out / "summary.json").exists()


def _seed_row(out: Path, seed: int) -> dict | None:
    """The row a killed run of the same settings wrote for ``seed`` (None: none)."""
    path = out / SEEDS / f"{seed}.json"
    if not path.exists():
        return None
    try:
        row = json.loads(path.read_text())
    except (OSError, ValueError):
        row = None
    if not isinstance(row, dict) or "final" not in row:
        raise ConfigError(str(path), "damaged", "delete it to train that seed again")
    return row


def _train_and_write(out: Path, settings: dict, progress: bool):
    """``run_baseline``'s work, in the folder it holds: the seeds one at a time, each seed's
    row written as it ends, so that the same command after a kill trains only the rest."""
    import sys

    from armrl.runs import environment, save_figure, write_json

    _require_sb3()
    import gymnasium

    import armrl.envs  # noqa: F401  (registers the ids)

    algo, env_name, env_kwargs = settings["algorithm"], settings["env"], settings["env_kwargs"]
    steps, minutes = settings["env_steps"], settings["minutes_per_seed"]
    gymnasium.make(ENVS[env_name], **env_kwargs).close()  # bad keywords fail before training
    if not (out / SETTINGS).exists():
        write_json(out / SETTINGS, settings)
    per_seed = {}
    for seed in settings["seeds"]:
        row = _seed_row(out, seed)
        kept = row is not None
        if not kept:
            row = train_seed(algo, env_name, seed, steps, minutes, env_kwargs)
            write_json(out / SEEDS / f"{seed}.json", row)
        per_seed[str(seed)] = row
        if progress:
            print(
                f"  {algo} seed {seed}: {row['env_steps']} env steps in "
                f"{row['wall_clock_s']:.0f} s, final {row['final']}"
                + (" (kept from the killed run)" if kept else ""),
                file=sys.stderr,
            )
    summary = {
        "experiment": f"baseline-{algo}",
        "env": ENVS[env_name],
        "env_kwargs": env_kwargs,
        "budget": {"env_steps": steps, "minutes_per_seed": minutes, "torch_threads": 1},
        "seeds": per_seed,
        "environment": environment(),
    }
    files = {}
    if env_name == "force-tracking":
        from armrl.report import figures

        curves = [np.asarray(r["survival_s"]) for r in per_seed.values() if r["survival_s"]]
        if curves:
            n = min(len(c) for c in curves)
            fig = figures.learning_curves(
                {algo.upper(): np.stack([c[:n] for c in curves])},
                None,
                "episode",
                "time before failure [s]",
                f"{algo.upper()} on ForceTracking-v0",
            )
            files["survival"] = save_figure(fig, out / "survival_per_trial.png")
    # Last: a folder with its summary holds a finished run (not continued, not written over).
    return {"summary": write_json(out / "summary.json", summary), **files}
