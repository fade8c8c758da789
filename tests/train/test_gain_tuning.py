"""`armrl tune-gains` (``armrl.train.gain_tuning``): its table, the kept gains against the rule,
a row against the training engine's own trial, and bad settings refused in one line."""

from __future__ import annotations

import json
import tomllib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armrl import cli
from armrl import config as cfg
from armrl.experiments import force as ef
from armrl.learn import td
from armrl.tasks import distribution as dist
from armrl.train import blocks as bf
from armrl.train import gain_tuning as gt

SMALL = [
    "--set",
    "tasks=3",
    "--set",
    "kp_force=[1.0]",
    "--set",
    "ki_force=[1.0]",
    "--set",
    "kd_normal=[1.0, 8.0]",
    "--set",
    "kp_speed=[1.0]",
    "--set",
    "ki_speed=[1.0]",
    "--set",
    "speed_ramp=[0.0]",
]


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    out = tmp_path_factory.mktemp("tune") / "run"
    assert (
        cli.main(["tune-gains", "--config", "force-gains-general", *SMALL, "--out", str(out)]) == 0
    )
    return out, json.loads((out / "gains.json").read_text())


def test_the_table_has_every_combination_and_keeps_by_its_rule(tuned):
    out, result = tuned
    rows = result["combinations"]
    assert [r["factors"]["kd_normal"] for r in rows] == [1.0, 8.0]
    design, high = rows
    assert design["median_cut_vs_design"] == 0.0 and design["lost"] == 0
    assert high["gains"]["kd_normal"] == 8.0 * 80.0
    # kept: the largest median cut among the combinations that lose nothing
    lossless = [r for r in rows if r["lost"] == 0]
    assert result["kept"] == max(lossless, key=lambda r: r["median_cut_vs_design"])
    table = tomllib.loads((out / "base-gains.toml").read_text())
    kept = result["kept"]["gains"]
    assert table["base_gains"] == kept
    # the table is a force config's [base_gains]
    sets = [f"base_gains.{k}={v}" for k, v in table["base_gains"].items()]
    config = cfg.load(cfg.ForceConfig, "force-hybrid-general", sets)
    assert config.base_gains.values() == table["base_gains"]


def test_a_row_is_the_training_engines_trial_of_the_controller_alone():
    """The longest of 4 drawn tasks with kd_normal x 8, kp_speed x 0.1 and a 0.3 s soft start,
    from the engine's blocks (``armrl.train.blocks``) with a zero learner: an independent path
    to the policy step the tuning runs."""
    tuning = cfg.load(cfg.GainTuningConfig, "force-gains-general")
    # no sensor noise: the two paths draw their noise from other keys
    quiet = tuning.train_distribution.model_copy(update={"sensor": cfg.DistributionConfig().sensor})
    small = tuning.model_copy(
        update={
            "tasks": 4,
            "kp_force": [1.0],
            "ki_force": [1.0],
            "kd_normal": [1.0, 8.0],
            "kp_speed": [1.0, 0.1],
            "ki_speed": [1.0],
            "speed_ramp": [0.0, 0.3],
            "train_distribution": quiet,
        }
    )
    rows, grid, _ = gt.rows(small)
    assert grid[7] == (1.0, 1.0, 8.0, 0.1, 1.0, 0.3)
    i = int(np.argmax(rows[7, :, 0]))
    config = cfg.load(
        cfg.ForceConfig,
        "force-hybrid-general",
        [
            "base_gains.kp_force=3",
            "base_gains.ki_force=20",
            "base_gains.kd_normal=640",
            "base_gains.kp_speed=30",
            "base_gains.ki_speed=1000",
            "base_gains.speed_ramp=0.3",
        ],
    )
    setup = ef.force_setup(config, config.task.stiffness[0])
    spec = quiet.spec()
    draw = dist.draw(spec, jax.random.fold_in(jax.random.key(tuning.seed), i))
    base = dist.as_profiles(dist.with_models(config.task.params(100.0), spec))
    task = setup.task._replace(task=dist.trial_params(base, draw))
    zero = jax.tree.map(jnp.zeros_like, td.init(setup.learner, jax.random.key(0)).actor)
    row = np.asarray(jax.jit(lambda w: bf.deterministic_trial(setup, w, task))(zero))
    assert row[0] > 1.0, "a trial this short tests little"
    np.testing.assert_allclose(rows[7, i, :4], row[:4], rtol=1e-4, atol=1e-6)
    # the speed loop's factor and the soft start reach the trial
    assert not np.allclose(rows[6, :, :4], rows[4, :, :4])
    assert not np.allclose(rows[7, :, :4], rows[6, :, :4])


@pytest.mark.parametrize(
    ("setting", "field"),
    [
        ("seed=1000", "seed"),
        ("kd_normal=[8.0]", "kd_normal"),
        ("ki_speed=[0.5]", "ki_speed"),
        ("speed_ramp=[0.2]", "speed_ramp"),
        ("tasks=0", "tasks"),
    ],
)
def test_bad_settings_are_one_line_naming_the_field(tmp_path, capsys, setting, field):
    args = ["tune-gains", "--config", "force-gains-general", "--set", setting]
    assert cli.main([*args, "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and field in err
    assert not (tmp_path / "run").exists()
