"""`armrl train --config force-ppo` end to end at a tiny budget: the run's files, its policies
acting as the engine judged them, a bad field, and resume after a real SIGKILL."""

from __future__ import annotations

import json
import struct
from types import SimpleNamespace
from typing import Any, NamedTuple

import numpy as np
import pytest
from compiled_runs import (
    assert_a_bad_field_exits_2_naming_it,
    assert_the_contact_frame_options_run,
    assert_the_null_control_has_its_own_rows,
    assert_the_saved_policies_run_as_the_engine_judged,
)
from conftest import assert_a_killed_run_resumes

from armrl import cli, policy

#: 2 seeds, 2 env copies x 32 blocks per update: 1.28 s of simulated time per update per seed.
TINY = [
    "train", "--config", "force-ppo",
    "--set", "seeds=2",
    "--set", "learner.num_envs=2",
    "--set", "learner.rollout_steps=32",
    "--set", "learner.minibatches=2",
    "--set", "learner.epochs=2",
    "--set", "learner.hidden=[16]",
    "--set", "max_trials=60",
    "--set", "unseen_stiffness=[300.0]",
]  # fmt: skip


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ppo") / "run"
    args = [*TINY, "--set", "simulated_seconds=12.8", "--set", "chunk_updates=5"]
    assert cli.main([*args, "--out", str(out)]) == 0
    return out


def test_a_tiny_run_writes_its_summary_and_policies(tiny_run):
    summary = json.loads((tiny_run / "summary.json").read_text())
    entry = summary["stiffness"]["100"]["learner"]
    assert sorted(entry["seeds"]) == ["0", "1"]
    for row in entry["seeds"].values():
        assert row["env_steps"] == 10 * 2 * 32  # 12.8 s / 1.28 s per update
        assert row["trials"] == len(row["survival_s"]) > 0
        assert set(row["final"]) >= {"mean_abs_force_error_N", "success"}
        # the actor after each of the 10 updates (fewer than RELAPSE_UPDATES = 20)
        assert row["relapse"]["runs"] == 10 and 0 <= row["relapse"]["pass_rate"] <= 1
    assert set(entry["criteria"]) >= {"seeds_with_success", "final_pass", "final_force_error_N"}
    assert len(entry["unseen_stiffness"]["300"]) == 2
    for seed in (0, 1):
        p = policy.load(tiny_run / "policies" / "k100" / f"seed{seed}.policy")
        assert p.kind == "ppo-force" and p.header["trained"]["seed"] == seed
    assert (tiny_run / "force_error_per_trial.png").is_file()


@pytest.mark.precision
def test_a_saved_policys_deterministic_run_is_the_engines(tiny_run):
    assert_the_saved_policies_run_as_the_engine_judged(tiny_run)


@pytest.mark.parametrize(
    "override, field",
    [
        ("learner.minibatches=7", "learner.minibatches"),
        ("learner.clip_range=0", "learner.clip_range"),
        ("learner.gamma=1.5", "learner.gamma"),
        ("learner.hidden=[]", "learner.hidden"),
    ],
)
def test_a_bad_algorithm_field_exits_2_naming_it(tmp_path, capsys, override, field):
    assert_a_bad_field_exits_2_naming_it(tmp_path, capsys, "force-ppo", override, field)


def test_a_killed_run_resumes_to_the_same_summary_and_policy_bytes(tmp_path):
    args = [*TINY, "--set", "simulated_seconds=38.4", "--set", "chunk_updates=1"]  # 30 chunks
    assert_a_killed_run_resumes(tmp_path, args, "k100-ppo.ckpt", 30)


@pytest.mark.parametrize(
    "preset, stiffness",
    [("force-ppo-randomized", "100"), ("force-ppo-profile", "300")],
)
def test_the_variant_presets_run_at_a_tiny_budget(tmp_path, preset, stiffness):
    """The randomized-stiffness and profile presets through the CLI, 2 updates per seed: their
    draws reach the env (the policy header records them) and the run writes its summary."""
    out = tmp_path / preset
    args = [*TINY, "--set", "simulated_seconds=2.56", "--set", "unseen_stiffness=[]"]
    args[2] = preset
    assert cli.main([*args, "--out", str(out)]) == 0
    entry = json.loads((out / "summary.json").read_text())["stiffness"][stiffness]["learner"]
    assert sorted(entry["seeds"]) == ["0", "1"]
    header = policy.load(out / "policies" / f"k{stiffness}" / "seed0.policy").header
    if preset == "force-ppo-randomized":
        assert header["train_stiffness_range"] == [30.0, 1500.0]
    else:
        assert header["trained"]["desired_force_draw"]["segments"] == 3
        assert header["features"]["set_point_lookahead"] == 0.2
        assert header["task"]["desired_force"]["kind"] == "steps"


@pytest.mark.slow
def test_force_ppo_meets_its_goal_at_100_n_per_m(tmp_path):
    """The preset on 10 seeds: every final deterministic run passes, mean |F - Fd| <= 0.010 N
    (SB3 PPO's figure, docs/results/learners.md); about 5 minutes on 2 CPU cores."""
    out = tmp_path / "force-ppo"
    assert cli.main(["train", "--config", "force-ppo", "--out", str(out)]) == 0
    criteria = json.loads((out / "summary.json").read_text())["stiffness"]["100"]["learner"][
        "criteria"
    ]
    assert criteria["seeds_with_success"] == criteria["final_pass"] == 10
    assert criteria["final_force_error_N"]["mean"] <= 0.010


def test_the_registry_criteria_are_what_a_force_ppo_run_writes():
    """A sweep may optimise exactly the numeric criteria ``criteria`` writes into a force-ppo
    run's summary (the registry's ``criteria`` for the force-ppo family); a seed without a
    success counts as its whole budget in the median."""
    from armrl import jobs
    from armrl.experiments import compiled_force, ppo_force

    final = {"mean_abs_force_error_N": 0.05, "mean_abs_velocity_error_cm_s": 0.1, "success": True}
    rows = {
        s: {"final": final, "simulated_s_to_first_success": t, "relapse": {"pass_rate": 1.0}}
        for s, t in ((0, 100.0), (1, None), (2, 300.0))
    }
    written = compiled_force.criteria(rows, {}, 6000.0, ppo_force.CRITERIA)
    numeric = set(written) - {"seeds", "summary", "unseen_pass"}
    names = jobs.resolve(jobs.family("force-ppo").criteria)(None)
    assert set(names) == numeric
    assert written["median_simulated_s_to_first_success"] == 300.0  # of 100, 300, 6000
    assert written["seeds_with_success"] == 2 and written["relapse_pass_rate"]["mean"] == 1.0


def test_a_sweep_of_force_ppo_accepts_its_criteria_and_names_the_others(tmp_path):
    """`armrl sweep --config force-ppo` checks its metric against the family's criteria."""
    from armrl.errors import ConfigError
    from armrl.tune import space as sp

    good = tmp_path / "good.toml"
    good.write_text(
        '[objective]\nmetric = "relapse_pass_rate"\ndirection = "maximize"\n'
        '[params]\n"learner.learning_rate" = { low = 1e-4, high = 1e-3, log = true }\n'
    )
    bad = tmp_path / "bad.toml"
    bad.write_text(good.read_text().replace("relapse_pass_rate", "median_trials_to_first_success"))
    assert sp.check_against(sp.load_space(good), "force-ppo", []).family == "force-ppo"
    with pytest.raises(ConfigError, match="allowed for this config: seeds_with_success"):
        sp.check_against(sp.load_space(bad), "force-ppo", [])


def test_the_null_control_writes_its_own_rows_beside_the_learners(tiny_run, tmp_path):
    """``null_control=true``: its own rows (its policy's steps with random signs, per
    minibatch), and its trials other than the learner's."""
    args = [*TINY, "--set", "simulated_seconds=12.8", "--set", "chunk_updates=5"]
    out = tmp_path / "null"
    assert_the_null_control_has_its_own_rows(tiny_run, args, out, "k100-ppo-null_control.ckpt")
    block = json.loads((out / "summary.json").read_text())["stiffness"]["100"]
    for seed, row in block["null_control"]["seeds"].items():
        assert row["survival_s"] != block["learner"]["seeds"][seed]["survival_s"]


class _Carry(NamedTuple):
    learner: Any
    snapshots: Any


class _Learner(NamedTuple):
    updates: Any


def test_the_best_rule_keeps_the_passing_snapshot_of_least_force_error(monkeypatch):
    """``final_policy = "best"`` on a ring of 20 snapshots after 25 updates (slot s holds the
    actor after update 21 + s for s < 5, 1 + s after): each toy actor is its own force error,
    judged by a stand-in for the deterministic run. Seed 0: the least passing error (update 24,
    its equal at update 23 is older); seed 1: no candidate passes, so the last actor."""
    from armrl.experiments import compiled_force as cf
    from armrl.train import ppo_force as pf

    updates = 25
    taken = [updates - (updates - 1 - s) % 20 for s in range(20)]
    assert taken[:5] == [21, 22, 23, 24, 25] and taken[5:] == list(range(6, 21))
    error = {0: {24: 0.02, 23: 0.02, 10: 0.05, 25: 0.06, 7: 0.01}, 1: {}}
    # seed 0's update 7 has the least error but fails on the speed: encoded as error + 1
    ring = np.array(
        [[error[i].get(u, 0.5) + (1.0 if (i, u) == (0, 7) else 0.0) for u in taken] for i in (0, 1)]
    )
    last = ring[:, taken.index(updates)]
    carry = _Carry(_Learner(np.full(2, updates)), ring[..., None])

    def judge(setup, actors):
        value = np.asarray(actors)[:, 0]
        force = np.where(value >= 1.0, value - 1.0, value)
        speed = np.where(value >= 1.0, 2.0, 0.1)
        ones = np.ones_like(value)
        return np.stack([10.0 * ones, force, speed, ones, 0.0 * ones], 1)

    monkeypatch.setattr(cf.compiled, "judge", judge)
    learner = cf.CompiledForceLearner(
        "toy", "toy", None, None, None, lambda c: last[:, None], (), None, (), pf.snapshot_actors
    )
    best = cf.kept_actors(SimpleNamespace(final_policy="best"), learner, None, carry)
    assert best.updates == [24, 25]
    np.testing.assert_allclose(np.asarray(best.actors)[:, 0], [0.02, last[1]])
    assert [r["runs"] for r in best.relapse] == [20, 20]
    assert best.relapse[0]["pass_rate"] == pytest.approx(4 / 20)  # 24, 23, 10, 25
    assert best.relapse[1]["pass_rate"] == 0.0
    kept = cf.kept_actors(SimpleNamespace(final_policy="last"), learner, None, carry)
    assert kept.updates == [25, 25] and kept.relapse == best.relapse
    np.testing.assert_allclose(np.asarray(kept.actors)[:, 0], last)


def _arrays_bytes(path):
    """A policy file's arrays (``armrl.policy``: magic, header size, header, arrays)."""
    raw = path.read_bytes()
    start = len(policy.MAGIC) + 8
    return raw[start + struct.unpack("<Q", raw[start - 8 : start])[0] :]


def test_the_best_rule_trains_the_same_and_writes_the_kept_update(tiny_run, tmp_path):
    """``final_policy=best`` on the tiny run: the same training, the summary and the policy
    header record the kept actor's update, and the policy files act as the engine judged."""
    out = tmp_path / "best"
    args = [*TINY, "--set", "simulated_seconds=12.8", "--set", "chunk_updates=5"]
    assert cli.main([*args, "--set", "final_policy=best", "--out", str(out)]) == 0
    best = json.loads((out / "summary.json").read_text())["stiffness"]["100"]["learner"]
    plain = json.loads((tiny_run / "summary.json").read_text())["stiffness"]["100"]["learner"]
    for seed, row in best["seeds"].items():
        other = plain["seeds"][seed]
        assert row["mean_abs_force_error_N"] == other["mean_abs_force_error_N"]
        assert row["relapse"] == other["relapse"]
        assert 1 <= row["final_policy_update"] <= 10
        kept_file = out / "policies" / "k100" / f"seed{seed}.policy"
        kept = policy.load(kept_file)
        if row["relapse"]["pass_rate"] == 0:  # no candidate passes: the last actor
            assert row["final_policy_update"] == 10 and row["final"] == other["final"]
            assert _arrays_bytes(kept_file) == _arrays_bytes(
                tiny_run / "policies" / "k100" / kept_file.name
            )
        else:
            assert row["final"]["success"]
        assert kept.header["trained"]["final_policy"] == {
            "rule": "best", "update": row["final_policy_update"]
        }  # fmt: skip
    assert_the_saved_policies_run_as_the_engine_judged(out)


@pytest.mark.precision
def test_contact_frame_inputs_and_tip_force_actions_run_as_the_engine_judged(tmp_path):
    """eF, eV, v.n, ∫eF, dF/dt and the time: 6 inputs."""
    tiny = [*TINY, "--set", "simulated_seconds=2.56"]
    assert_the_contact_frame_options_run(tmp_path, tiny, {"time_feature": 0.25}, 6)


def test_a_linear_learning_rate_decay_runs_over_the_budgets_updates(tmp_path):
    """``learning_rate_decay = "linear"``: the Adam step falls to 0 over the run's 3 updates
    (3.84 s at 1.28 s per update), which the header records; the policies differ from those
    of the constant step on the same budget, whose header has no ``decay_updates``."""
    args = [*TINY, "--set", "simulated_seconds=3.84"]
    decay = ["--set", "learner.learning_rate_decay=linear"]
    assert cli.main([*args, *decay, "--out", str(tmp_path / "decay")]) == 0
    assert cli.main([*args, "--out", str(tmp_path / "constant")]) == 0
    got = policy.load(tmp_path / "decay" / "policies" / "k100" / "seed0.policy")
    plain = policy.load(tmp_path / "constant" / "policies" / "k100" / "seed0.policy")
    assert got.header["learner"]["decay_updates"] == 3
    assert "decay_updates" not in plain.header["learner"]
    assert not np.array_equal(np.asarray(got.weights[0][0]), np.asarray(plain.weights[0][0]))
