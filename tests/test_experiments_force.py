"""Paper Sec. 4 experiment: 20-trial smoke run of the command, summary schema, exact replay."""

from __future__ import annotations

import json

import jax
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from armrl import cli
from armrl.experiments.paper_force import summarise
from armrl.learn import srv
from armrl.tasks import force_tracking as ft
from armrl.train.engine import seed_groups
from armrl.train.srv_force import replay_trial, train

PER_TRIAL = (
    "survival_s",
    "mean_abs_force_error_N",
    "mean_abs_velocity_error_cm_s",
    "contact_fraction",
)


def test_force_tracking_command_smoke(tmp_path):
    out = tmp_path / "ft"
    assert cli.main(["force-tracking", "--seeds", "2", "--trials", "20", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["seeds"]) == {"0", "1"}
    for seed in summary["seeds"].values():
        assert seed["first_success_trial"] is None or isinstance(seed["first_success_trial"], int)
        for name in PER_TRIAL:
            values = seed[name]
            assert len(values) == 20 and all(np.isfinite(values))
        assert all(0.0 < s <= 10.0 for s in seed["survival_s"])
        assert all(0.0 <= c <= 1.0 for c in seed["contact_fraction"])
    for name in (
        "fig4_survival",
        "force_error_per_trial",
        "fig5_force",
        "fig6_velocity",
        "fig7_joints",
    ):
        assert (out / f"{name}.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    "args, field",
    [
        (["--path", "square"], "--path"),
        (["--seeds", "0"], "seeds"),
        (["--contact-loss-grace", "nan"], "--contact-loss-grace"),
        (["--set", "learner.alpha=-1"], "learner.alpha"),
    ],
)
def test_bad_arguments_exit_2(tmp_path, capsys, args, field):
    assert cli.main(["force-tracking", "--out", str(tmp_path / "x"), *args]) == 2
    assert capsys.readouterr().err.startswith(f"armrl: error: {field}:")
    assert not (tmp_path / "x").exists()


def test_training_is_deterministic_and_replay_is_exact():
    task = ft.make_params("circle")
    config = srv.SRVConfig()
    a, a_metrics = train(task, config, [3, 4], 8, chunk_steps=2000, progress=None)
    _, b_metrics = train(task, config, [3, 4], 8, chunk_steps=2000, progress=None)
    jax.tree.map(np.testing.assert_array_equal, a_metrics, b_metrics)
    # Chunk size does not change the numbers.
    _, c_metrics = train(task, config, [3, 4], 8, chunk_steps=700, progress=None)
    jax.tree.map(np.testing.assert_array_equal, a_metrics, c_metrics)
    # The replayed best trial lasts exactly as long as it did in training.
    snap = jax.tree.map(lambda x: x[1], a.best)
    trace = jax.jit(lambda s: replay_trial(task, config, s, 10_000))(snap)
    assert int(trace.steps) == int(a.best_steps[1])
    summary = summarise(jax.tree.map(lambda x: x[1], a_metrics), 8, 1e-3)
    assert max(summary["survival_s"]) == pytest.approx(int(trace.steps) * 1e-3)


@given(st.integers(1, 200), st.integers(1, 16))
def test_seed_groups_cover_every_seed_once_in_equal_groups(n, size):
    index = seed_groups(n, size)
    assert index.shape[1] <= size
    # In order; only the last group is padded, by repeating the last seed, fewer than one per group.
    np.testing.assert_array_equal(index.ravel()[:n], np.arange(n))
    assert set(index.ravel()[n:]) <= {n - 1}
    assert index.size - n < index.shape[0]


def test_grouped_training_equals_each_group_trained_alone():
    task, config = ft.make_params("circle"), srv.SRVConfig()
    # 8 trials in 2000-step chunks of two seeds: the deterministic-training test's program
    kw = dict(chunk_steps=2000, progress=None)
    # Three seeds in groups of two: [0, 1] and [2, 2 (padding)], run on two devices where
    # armrl.xla gave two; each group alone runs on the default device.
    _, grouped = train(task, config, [0, 1, 2], 8, group_size=2, **kw)
    _, first = train(task, config, [0, 1], 8, **kw)
    _, second = train(task, config, [2, 2], 8, **kw)
    for g, a, b in zip(grouped, first, second, strict=True):
        np.testing.assert_array_equal(g, np.concatenate([a, b[:1]]))


def test_no_recompilation_across_seeds_rates_and_stiffness():
    from armrl.train.srv_force import init_carry, make_chunk, traced_values

    config = srv.SRVConfig()
    chunk = make_chunk(config, 50)
    for seeds, alpha, k in (([0, 1], 0.01, 100.0), ([5, 6], 0.002, 100.0), ([0, 1], 0.01, 300.0)):
        task = ft.make_params("circle", stiffness=k)
        keys = jax.vmap(jax.random.key)(np.asarray(seeds, dtype=np.uint32))
        carry = jax.vmap(lambda key, task=task: init_carry(task, config, key))(keys)
        hyper = traced_values(config._replace(alpha=alpha))
        jax.block_until_ready(chunk(carry, task, hyper, 10, 10_000))
    assert chunk._cache_size() == 1


def test_config_fields_reach_the_task_and_learner():
    from armrl import config as cfg
    from armrl.experiments.paper_force import build_section4

    config = cfg.load(
        cfg.ForceTrackingConfig,
        None,
        [
            "task.surface=line",
            "task.stiffness=300",
            "task.duration=2",
            "learner.alpha=0.002",
            "task.contact_loss_grace=0.5",
            "task.direction=cw",
        ],
    )
    task, learner, trial_steps = build_section4(config)
    assert float(task.plant.surface.stiffness) == 300.0
    assert float(task.plant.surface.direction) == -1.0
    assert float(task.contact_loss_grace) == 0.5
    assert learner.alpha == 0.002 and trial_steps == 2000


def test_animate_writes_a_gif_and_rejects_bad_runs(tmp_path, capsys):
    run = tmp_path / "run"
    assert cli.main(["force-tracking", "--seeds", "1", "--trials", "3", "--out", str(run)]) == 0
    assert cli.main(["animate", str(run), "--trial", "last", "--fps", "10"]) == 0
    gif = run / "last_trial.gif"
    assert gif.read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    capsys.readouterr()
    assert cli.main(["animate", str(run), "--trial", "middle"]) == 2
    assert capsys.readouterr().err.startswith("armrl: error: --trial:")
    (run / "traces.npz").write_bytes(b"PK\x03\x04 truncated")
    assert cli.main(["animate", str(run), "--trial", "best"]) == 2
    assert "corrupt" in capsys.readouterr().err
    assert cli.main(["animate", str(tmp_path / "nowhere")]) == 2


def test_evaluate_and_plot_commands(tmp_path, capsys):
    run = tmp_path / "run"
    assert cli.main(["force-tracking", "--seeds", "2", "--trials", "5", "--out", str(run)]) == 0
    assert cli.main(["evaluate", str(run)]) == 0
    first = json.loads((run / "evaluations" / "trained.json").read_text())
    assert cli.main(["evaluate", str(run)]) == 0
    again = json.loads((run / "evaluations" / "trained.json").read_text())
    assert again == first  # deterministic
    seeds = first["groups"]["k100"]["seeds"]
    assert sorted(seeds) == ["0", "1"]
    for row in seeds.values():
        assert 0.0 < row["survival_s"] <= 10.0 and 0.0 <= row["contact_fraction"] <= 1.0
    assert cli.main(["evaluate", str(run), "--set", "stiffness=1000"]) == 0
    other = json.loads((run / "evaluations" / "stiffness-1000.json").read_text())
    assert other["overrides"] == ["stiffness=1000"]
    assert other["groups"]["k100"]["seeds"] != seeds
    assert other["groups"]["k100"]["task"]["stiffness"] == 1000.0
    (run / "fig4_survival.png").unlink()
    assert cli.main(["plot", str(run)]) == 0
    assert (run / "fig4_survival.png").read_bytes()[:4] == b"\x89PNG"
    capsys.readouterr()
    assert cli.main(["evaluate", str(run), "--set", "stiffness=-1"]) == 2
    assert capsys.readouterr().err.startswith("armrl: error: stiffness:")
    (run / "policies" / "k100" / "seed1.policy").write_bytes(b"ARMRL-POLICY\n")
    assert cli.main(["evaluate", str(run)]) == 2
    assert capsys.readouterr().err.startswith("armrl: error: policy:")
