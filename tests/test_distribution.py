"""Task distributions (armrl.tasks.distribution), the switchable surface, the
[train_distribution] table and the held-out suites."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from armrl import cli
from armrl import config as cfg
from armrl.errors import ConfigError
from armrl.sim import contact, plants
from armrl.sim import surfaces as S
from armrl.tasks import distribution as dist
from armrl.tasks import force_tracking as ft
from armrl.tasks import profile

WIDE = dist.Distribution(
    surface=dist.Choices((0, 1, 2)),
    radius=dist.Range(0.05, 0.12),
    stiffness=dist.Range(30.0, 3000.0, log=True),
    desired_force=dist.SetPointDraw(0.5, 2.0, dist.PROFILE_KINDS, max_frequency=1.0),
    desired_speed=dist.SetPointDraw(2.0, 8.0),
    surface_mass=dist.Range(0.02, 1.0),
    surface_damping=dist.Range(0.0, 20.0),
    friction=dist.Choices((0.0, 0.1, 0.3)),
    sensor_noise=dist.Range(0.0, 0.05),
    q1_deg=dist.Range(40.0, 50.0),
    q2_deg=dist.Range(-50.0, -40.0),
)


@pytest.fixture(scope="module")
def batch():
    keys = jax.random.split(jax.random.key(7), 400)
    return jax.jit(jax.vmap(lambda k: dist.draw(WIDE, k)))(keys)


def test_a_draw_is_the_same_for_the_same_key_and_differs_for_another():
    draw = jax.jit(lambda k: dist.draw(WIDE, k))
    one = draw(jax.random.key(3))
    again = draw(jax.random.key(3))
    other = draw(jax.random.key(4))
    for a, b in zip(jax.tree.leaves(one), jax.tree.leaves(again), strict=True):
        np.testing.assert_array_equal(a, b)
    assert float(one.stiffness) != float(other.stiffness)
    # A field's value does not depend on which other fields are drawn (fold_in per field).
    alone = dist.draw(dist.Distribution(stiffness=WIDE.stiffness), jax.random.key(3))
    assert float(alone.stiffness) == float(one.stiffness)
    assert alone.surface is None and alone.desired_force is None


def test_every_drawn_value_lies_within_its_range(batch):
    for name in ("radius", "surface_mass", "surface_damping", "sensor_noise", "q1_deg", "q2_deg"):
        r = getattr(WIDE, name)
        x = np.asarray(getattr(batch, name))
        assert x.min() >= r.low and x.max() <= r.high, name
        assert x.max() - x.min() > 0.8 * (r.high - r.low), name  # spread over the range
    k = np.asarray(batch.stiffness)
    assert k.min() >= 30.0 * (1 - 1e-6) and k.max() <= 3000.0 * (1 + 1e-6)
    # log-uniform: the median near the geometric mean (sqrt(30 * 3000) = 300 N/m), not 1515
    assert 200.0 < np.median(k) < 450.0
    assert set(np.asarray(batch.surface).tolist()) == {0, 1, 2}
    assert set(np.asarray(batch.friction).tolist()) == set(np.float32([0.0, 0.1, 0.3]).tolist())


def test_drawn_set_points_stay_within_their_levels_and_cover_every_kind(batch):
    fd = batch.desired_force
    t = jnp.linspace(0.0, 10.0, 501)
    values = np.asarray(jax.vmap(lambda p: profile.value(p, t))(fd))
    assert values.min() >= 0.5 - 1e-5 and values.max() <= 2.0 + 1e-5
    sine = np.asarray(fd.amplitude) > 0
    ramp = np.asarray(fd.linear) > 0
    flat = np.ptp(np.asarray(fd.values), axis=1) == 0
    steps = ~sine & ~ramp & ~flat
    assert min(sine.sum(), ramp.sum(), steps.sum(), (flat & ~sine).sum()) > 50
    assert np.asarray(fd.frequency).max() <= 1.0
    assert np.all(np.asarray(fd.frequency)[~sine] == 0)
    vd = np.asarray(jax.vmap(lambda p: profile.value(p, t))(batch.desired_speed))
    assert np.all(np.ptp(vd, axis=1) == 0) and vd.min() >= 2.0 and vd.max() <= 8.0


def test_the_trained_draws_are_special_cases_of_the_one_draw():
    """force-td-randomized's stiffness and force-td-profile's steps: the training loop's draws
    are the distribution's rules (the programs' jaxprs are unchanged: see the module
    docstring of armrl.train.blocks)."""
    from armrl.train import blocks as bf

    key = jax.random.key(11)
    bt = bf.make_setup().task
    k = bf.draw_stiffness(bt, (30.0, 1500.0), key)
    lo, hi = math.log(30.0), math.log(1500.0)
    assert float(k) == float(jnp.exp(jax.random.uniform(key, (), minval=lo, maxval=hi)))
    steps = bf.draw_force_profile((0.5, 1.5, 3, 1.0), key)
    expected = profile.random_steps(key, 0.5, 1.5, 3, 10.0, 1.0)
    np.testing.assert_array_equal(steps.values, expected.values)
    np.testing.assert_array_equal(steps.times, expected.times)


@pytest.mark.parametrize("name", ["line", "bore", "disc"])
def test_the_switched_surface_equals_each_fixed_surface(name):
    tip = S.start_tip(plants.TwoLinkPlant().arm, jnp.radians(jnp.array([45.0, -45.0])))
    k, fd, radius = 250.0, 1.3, 0.06
    fixed = S.place_surface(name, tip, k, fd, 1.0, radius)
    switched = S.place_switched(S.SWITCHED_KINDS[name], tip, k, fd, 1.0, radius)
    for a, b in zip(jax.tree.leaves(switched.fixed()), jax.tree.leaves(fixed), strict=True):
        np.testing.assert_array_equal(a, b)
    assert float(switched.stiffness) == k and float(switched.direction) == 1.0
    points = tip + 0.03 * jax.random.normal(jax.random.key(0), (64, 2))
    for law in (S.contact_frame, S.normal_force, contact.curvature):
        for a, b in zip(
            jax.tree.leaves(law(switched, points)), jax.tree.leaves(law(fixed, points)), strict=True
        ):
            np.testing.assert_array_equal(a, b)
    for a, b in zip(
        S.tip_force(switched, points[:, 0], points[:, 1]),
        S.tip_force(fixed, points[:, 0], points[:, 1]),
        strict=True,
    ):
        np.testing.assert_array_equal(a, b)
    # The same arm on either, 300 steps of the conventional controller's torque: the same
    # states (XLA may fuse the two programs differently: float32 last bits).
    q0 = jnp.radians(jnp.array([45.0, -45.0]))

    def run(surface):
        plant = plants.TwoLinkPlant(surface=surface)
        torques = jnp.tile(jnp.array([[1.5, 0.5]]), (300, 1))
        return plants.simulate(plant, plants.initial_state(plant, q0), torques)[0]

    np.testing.assert_allclose(run(switched).q, run(fixed).q, rtol=1e-6, atol=1e-7)


def test_a_drawn_task_starts_pressed_at_its_fd(batch):
    """Every trial's surface is re-placed for its kind, radius, k, Fd(0) and start angles: at
    the reset the tip lies Fd(0) / k inside it, so the spring's force k d is Fd(0) (the true
    force on a massless surface; a surface with mass adds m d''(0))."""
    base = dist.with_models(ft.make_params(contact_loss_grace=0.1), WIDE)
    some = jax.tree.map(lambda x: x[:16], batch)

    def start(d):
        task = dist.trial_params(base, d)
        surface = task.plant.surface
        tip = S.start_tip(task.plant.arm, task.q0)
        depth = S.contact_frame(surface, tip)[0]
        return surface.stiffness * depth, task.desired_force, task.q0

    spring, fd, q0 = jax.jit(jax.vmap(start))(some)
    np.testing.assert_allclose(spring, fd, rtol=2e-4)
    np.testing.assert_allclose(np.degrees(q0), np.stack([some.q1_deg, some.q2_deg], -1), rtol=1e-5)


def test_the_corners_are_each_end_of_each_field():
    corners = dict(dist.corners(WIDE))
    n = sum(len(f.values) if isinstance(f, dist.Choices) else 2 for f in WIDE if f is not None)
    assert len(corners) == 1 + n + 2
    assert float(corners["stiffness=low"].stiffness) == 30.0
    assert float(corners["all=high"].radius) == pytest.approx(0.12)
    assert float(corners["centre"].stiffness) == pytest.approx(300.0)
    assert int(corners["surface=disc"].surface) == 2


@pytest.mark.parametrize("preset", ["force-td-general", "force-ppo-general"])
def test_the_distribution_table_reads_and_refuses_bad_fields(preset):
    config = cfg.load_any(preset)
    spec = config.train_distribution.spec()
    assert spec.stiffness == dist.Range(30.0, 3000.0, True)
    assert spec.surface == dist.Choices((1, 0, 2))
    bad = {
        "train_distribution.radius={low=0.2, high=0.1}": "train_distribution.radius.high",
        "train_distribution.radius={low=0.01, high=0.5}": "train_distribution.radius.high",
        "train_distribution.stiffness={low=0.0, high=10.0, log=true}": "stiffness.low",
        "train_distribution.surface={choices=['cube']}": "train_distribution.surface.choices",
        "train_distribution.contact={surface_mass={low=0.0, high=1.0}}": "surface_mass.low",
        "train_distribution.sensor={delay={low=0.0, high=0.003}}": "sensor.delay",
        "train_distribution.desired_force={low=0.0, high=2.0}": "desired_force.low",
        "train_distribution.friction={low=0.0, high=0.3}": "train_distribution.friction",
        "train_stiffness_range=[30.0, 300.0]": "train_stiffness_range",
    }
    for override, field in bad.items():
        with pytest.raises(ConfigError) as err:
            cfg.load_any(preset, [override])
        assert field in err.value.field or field in str(err.value), (override, str(err.value))


def test_a_bad_distribution_field_exits_2_with_one_line(tmp_path, capsys):
    args = ["train", "--config", "force-td-general", "--out", str(tmp_path / "r")]
    bad = "train_distribution.radius={low=0.12, high=0.05}"
    assert cli.main([*args, "--set", bad]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "train_distribution.radius.high" in err


def test_the_named_suites_hold_50_held_out_tasks_or_more():
    from armrl.train import suite

    assert suite.suite_names()
    for name in suite.suite_names():
        s = suite.load_suite(name)
        assert s.tasks >= 50 and s.corners and s.seed >= 1000  # training seeds are < 1000
    small = {"surface": {"choices": ["line", "disc"]}, "stiffness": {"low": 50.0, "high": 500.0}}
    s = cfg.load_dict(cfg.SuiteConfig, {"seed": 4000, "tasks": 5, "distribution": small})
    names, spec, draws = suite.suite_draws(s)
    assert len(names) == s.tasks + len(dist.corners(spec))
    key = jax.random.fold_in(jax.random.key(s.seed), 3)
    third = jax.jit(lambda k: dist.draw(spec, k))(key)  # the same draw
    for a, b in zip(
        jax.tree.leaves(third), jax.tree.leaves(jax.tree.map(lambda x: x[3], draws)), strict=True
    ):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ConfigError, match="--suite"):
        suite.load_suite("no-such-suite")


@pytest.mark.slow
def test_a_general_run_trains_and_its_suite_table_is_written(tmp_path):
    """A tiny force-hybrid-general run (2 seeds, 20 s) and a 2-task suite with its corners
    (compiles dominate: about a minute on 2 cores)."""
    import json

    run = tmp_path / "run"
    args = ["train", "--config", "force-hybrid-general", "--set", "seeds=2"]
    args += ["--set", "simulated_seconds=20", "--set", "max_trials=5"]
    args += ["--set", "null_control=false"]
    assert cli.main([*args, "--out", str(run)]) == 0
    summary = json.loads((run / "summary.json").read_text())
    trials = [s["trials"] for s in summary["stiffness"]["100"]["learner"]["seeds"].values()]
    assert min(trials) >= 1
    suite_file = tmp_path / "small.toml"
    suite_file.write_text(
        "seed = 5000\ntasks = 2\ncorners = true\n[distribution]\n"
        'surface = {choices = ["line", "disc"]}\nstiffness = {low = 50.0, high = 500.0}\n'
    )
    assert cli.main(["evaluate", str(run), "--suite", str(suite_file)]) == 0
    table = json.loads((run / "evaluations" / "suite-small.json").read_text())
    tasks = table["groups"]["k100"]["tasks"]
    assert len(tasks) == 2 + 1 + 2 + 2 + 2
    assert all(set(t["seeds"]) == {"0", "1"} for t in tasks)
    assert "controller_alone" in tasks[0]
    assert (run / "evaluations" / "suite-small.md").read_text().count("| corner:") == 7
    # the preset's PID has tuned gains (base_gains): that PID alone is judged too
    summary = table["groups"]["k100"]["summary"]
    assert all("base_alone" in t for t in tasks)
    assert summary["tasks_controller_passes_and_base_alone_fails"] >= 0
    assert any(
        t["base_alone"]["mean_abs_force_error_N"] != t["controller_alone"]["mean_abs_force_error_N"]
        for t in tasks
    )


def test_the_suite_judges_a_tuned_base_alone_and_not_the_design_twice():
    from armrl import policy as pol
    from armrl.control import force as force_control
    from armrl.train import suite

    design = force_control.ForceControlParams(desired_force=1.0, desired_speed=0.05)
    spec = pol.PolicySpec("td-force", 20, 1e-3, 1.0, 5.0, (0.7, -0.7), (1.0, 0.5), base=design)
    assert suite.own_base_spec(spec) is None
    assert suite.own_base_spec(spec._replace(base=None)) is None
    tuned = spec._replace(base=design._replace(kd_normal=320.0), gain_action=True)
    own = suite.own_base_spec(tuned)
    assert own.base.kd_normal == 320.0 and own.action_scale == (0.0, 0.0)
    assert not own.gain_action and not own.tip_force_action


def test_a_drawn_task_is_the_task_its_values_configure():
    """trial_params of drawn values gives the ForceTask those values configure (an
    independent path: the config's make_params)."""
    spec = cfg.load_any("force-td-general").train_distribution.spec()
    base = cfg.load_any("force-td-general").task.params(100.0)
    d = dict(dist.corners(spec))["surface=disc"]
    task = dist.trial_params(dist.with_models(base, spec), d)
    same = cfg.load_dict(
        cfg.ForceTask,
        {
            "surface": "disc",
            "radius": float(d.radius),
            "stiffness": float(d.stiffness),
            "desired_force": float(d.desired_force.values[0]),
            "desired_speed": float(d.desired_speed.values[0]),
            "q0_deg": [float(d.q1_deg), float(d.q2_deg)],
            "contact": {
                "surface_mass": float(d.surface_mass),
                "surface_damping": float(d.surface_damping),
                "friction": float(d.friction),
            },
            "sensor": {"noise": float(d.sensor_noise)},
        },
    ).params()
    placed = jax.tree.leaves(task.plant.surface.fixed())
    for a, b in zip(placed, jax.tree.leaves(same.plant.surface), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-7)
    for name in ("mass", "damping", "friction"):
        assert float(getattr(task.plant.contact, name)) == pytest.approx(
            getattr(same.plant.contact, name)
        )
    assert task.plant.contact.massive and same.plant.contact.massive
    assert float(task.plant.sensor.noise) == pytest.approx(same.plant.sensor.noise)
    np.testing.assert_allclose(task.q0, same.q0, rtol=1e-6)
    assert float(task.desired_force) == pytest.approx(same.desired_force)


def test_force_td_contact_draws_the_surface_and_the_sensor_and_keeps_the_rest():
    """``force-td-contact``: each trial's surface mass, damping and sensor noise drawn within
    the preset's ranges, a massive surface on every trial, the 2 ms sensor delay (two 1 ms
    samples) on every trial, every other field force-td's task, and each seed keeping its best
    recent actor (``final_policy``)."""
    config = cfg.load_any("force-td-contact")
    td = cfg.load_any("force-td")
    spec = config.train_distribution.spec()
    base = dist.with_models(config.task.params(100.0), spec)
    keys = jax.random.split(jax.random.key(3), 64)
    draws = jax.vmap(lambda k: dist.draw(spec, k))(keys)
    tasks = jax.vmap(lambda d: dist.trial_params(base, d))(draws)
    contact_ = tasks.plant.contact
    assert 0.02 <= float(contact_.mass.min()) and float(contact_.mass.max()) <= 0.7
    assert float(contact_.mass.max() - contact_.mass.min()) > 0.3  # drawn, not fixed
    assert 0.0 <= float(contact_.damping.min()) and float(contact_.damping.max()) <= 10.0
    noise = tasks.plant.sensor.noise
    assert 0.0 <= float(noise.min()) and float(noise.max()) <= 0.03 and float(noise.std()) > 0
    assert tasks.plant.contact.massive and tasks.plant.sensor.delay_steps == 2
    assert config.task.stiffness == td.task.stiffness == [100.0]
    np.testing.assert_allclose(tasks.q0, np.broadcast_to(td.task.params(100.0).q0, tasks.q0.shape))
    assert config.learner == td.learner and config.task.surface == td.task.surface
    assert config.final_policy == "best" and td.final_policy == "last"
