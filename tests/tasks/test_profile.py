"""Set-point profiles: every kind against its closed form, csv rows interpolated, bad profiles
named with exit 2, random task tables never crashing the loader, and a varying Fd reaching the
cost, the features and the conventional controller."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from armrl import cli
from armrl import config as cfg
from armrl.errors import ConfigError
from armrl.tasks import force_blocks as fb
from armrl.tasks import force_tracking as ft
from armrl.tasks import profile

T = np.linspace(-1.0, 12.0, 1301)


def _load(text: str):
    return cfg.load(cfg.ForceConfig, None, [f"task.desired_force={text}"]).task.desired_force


def test_each_kind_equals_its_closed_form():
    steps = cfg.profile_of(_load('{kind="steps", times=[0.0, 3.0, 6.0], values=[0.5, 1.5, 1.0]}'))
    expected = np.where(T < 3.0, 0.5, np.where(T < 6.0, 1.5, 1.0))
    np.testing.assert_allclose(profile.value(steps, T), expected, rtol=1e-6)

    ramp = cfg.profile_of(_load('{kind="ramp", times=[1.0, 5.0], values=[0.5, 1.5]}'))
    expected = np.clip(0.5 + (T - 1.0) / 4.0, 0.5, 1.5)
    np.testing.assert_allclose(profile.value(ramp, T), expected, rtol=1e-6)

    sine = cfg.profile_of(_load('{kind="sine", offset=1.0, amplitude=0.3, frequency=0.5}'))
    expected = 1.0 + 0.3 * np.sin(2 * math.pi * 0.5 * T)
    np.testing.assert_allclose(profile.value(sine, T), expected, rtol=1e-5, atol=1e-6)

    assert cfg.profile_of(2.5) == profile.constant(2.5)
    np.testing.assert_allclose(profile.value(profile.constant(2.5), T), 2.5)
    np.testing.assert_allclose(
        profile.change_ahead(steps, jnp.asarray([2.7, 2.9, 3.1]), 0.2), [0.0, 1.0, 0.0]
    )


def test_csv_rows_interpolate_like_numpy(tmp_path):
    t = np.linspace(0.0, 10.0, 41)
    v = 1.0 + 0.4 * np.sin(t) ** 2
    path = tmp_path / "fd.csv"
    path.write_text("t, force\n" + "".join(f"{a}, {b}\n" for a, b in zip(t, v, strict=True)))
    spec = _load(f'{{kind="csv", file="{path}"}}')
    grid = np.linspace(0.0, 10.0, 997)
    np.testing.assert_allclose(
        profile.value(cfg.profile_of(spec), grid), np.interp(grid, t, v), rtol=1e-6
    )
    # the resolved config holds the rows: it reloads without the file
    config = cfg.load(cfg.ForceConfig, None, [f'task.desired_force={{kind="csv", file="{path}"}}'])
    saved = tmp_path / "config.toml"
    saved.write_text(cfg.to_toml(config))
    path.unlink()
    assert cfg.load(cfg.ForceConfig, saved) == config


@pytest.mark.parametrize(
    "rows, message",
    [
        ("0, 1.0\n1, nan\n2, 1.0\n", "non-finite"),
        ("0, 1.0\n", "at least 2"),
        ("0, 1.0\n2, 1.2\n1, 1.0\n", "strictly increasing"),
        ("0, 1.0\n1, abc\n", "row 2"),
    ],
)
def test_bad_csv_exits_2_naming_the_field(tmp_path, capsys, rows, message):
    path = tmp_path / "fd.csv"
    path.write_text(rows)
    out = tmp_path / "never"
    args = ["train", "--config", "force-td", "--out", str(out)]
    args += ["--set", f'task.desired_force={{kind="csv", file="{path}"}}']
    assert cli.main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("armrl: error: task.desired_force.csv:") and message in err
    assert "\n" not in err and not out.exists()


@pytest.mark.parametrize(
    "value, field",
    [
        ('{kind="wave", times=[0.0]}', "desired_force"),
        ('{kind="steps", times=[0.0, 2.0, 1.0], values=[1.0, 1.0, 1.0]}', "desired_force.steps"),
        ('{kind="steps", times=[0.0, 1.0], values=[1.0]}', "desired_force.steps"),
        ('{kind="ramp", times=[0.0], values=[1.0]}', "desired_force.ramp.times"),
        ('{kind="sine", offset=1, amplitude=-0.1, frequency=1}', "desired_force.sine.amplitude"),
        ('{kind="sine", offset=1.0, amplitude=1.5, frequency=1.0}', "desired_force"),
        ('{kind="csv", file="no/such.csv"}', "desired_force.csv"),
        ("-1", "desired_force"),
    ],
)
def test_bad_profiles_name_the_field(value, field):
    with pytest.raises(ConfigError) as info:
        cfg.load(cfg.ForceConfig, "force-td", [f"task.desired_force={value}"])
    assert str(info.value).startswith(f"task.{field}: got ")


def test_bad_training_draw_and_task_radius_name_the_field():
    with pytest.raises(ConfigError, match=r"^train_desired_force: .*low must be < high"):
        cfg.load(cfg.ForceConfig, None, ["train_desired_force={low=1.5, high=0.5}"])
    with pytest.raises(ConfigError, match=r"^radius: got -1"):
        cfg.load(cfg.ForceTask, None, ["radius=-1"])


_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-5, 5),
    st.text(max_size=4),
    st.lists(st.floats(-2, 12), max_size=4),
    st.booleans(),
)
_PROFILES = st.fixed_dictionaries(
    {"kind": st.sampled_from(["steps", "ramp", "sine", "csv", "other"])},
    optional={
        "times": st.lists(st.floats(-1, 12), max_size=4),
        "values": st.lists(st.one_of(st.floats(-1, 3), st.just(math.nan)), max_size=4),
        "offset": _VALUES,
        "amplitude": _VALUES,
        "frequency": _VALUES,
        "file": st.text(max_size=6),
    },
)
_TASKS = st.dictionaries(
    st.sampled_from(
        [
            "surface",
            "stiffness",
            "radius",
            "direction",
            "desired_force",
            "desired_speed",
            "contact_loss_grace",
            "q0_deg",
            "duration",
            "failure_cost",
            "arm",
            "colour",
        ]
    ),
    st.one_of(_VALUES, _PROFILES),
    max_size=5,
)


@settings(max_examples=150, deadline=None)
@given(_TASKS)
@example({"desired_force": 3.4028235677973366e38})  # finite in float64, inf in float32
def test_random_task_tables_load_or_fail_with_one_config_error(table):
    for model in (cfg.SimulateConfig, cfg.ForceConfig, cfg.ForceTrackingConfig):
        try:
            cfg.load_dict(model, {"task": table})
        except ConfigError as exc:
            assert "\n" not in str(exc) and str(exc).startswith("task")
    try:
        task = cfg.load_dict(cfg.ForceTask, table)
    except ConfigError as exc:
        assert "\n" not in str(exc)
        return
    low, _ = cfg.profile_range(task.desired_force)
    assert low > 0
    assert np.isfinite(np.asarray(profile.value(cfg.profile_of(task.desired_force), T))).all()


def test_random_steps_stay_in_range_and_repeat_per_key():
    key = jax.random.key(3)
    draw = profile.random_steps(key, 0.5, 1.5, 4, 10.0, 1.0)
    again = profile.random_steps(key, 0.5, 1.5, 4, 10.0, 1.0)
    np.testing.assert_array_equal(draw.times, again.times)
    np.testing.assert_array_equal(draw.values, again.values)
    times = np.asarray(draw.times)
    assert times[0] == 0.0 and np.all(np.diff(times) >= 0)
    assert np.all((times[1:] >= 1.0) & (times[1:] <= 9.0))
    assert np.all((np.asarray(draw.values) >= 0.5) & (np.asarray(draw.values) <= 1.5))


def test_settling_times_of_a_first_order_response():
    # F approaches each level as exp(-(t - t_i) / tau): it stays within the band from
    # tau ln(|jump| / band) on (closed form).
    prof = profile.steps([0.0, 3.0, 6.0], [0.5, 1.5, 1.0])
    tau, band, dt = 0.2, 0.05, 1e-3
    t = dt * np.arange(1, 10_001)
    level = np.asarray(profile.value(prof, t))
    force = np.empty_like(t)
    start, previous = 0.0, 0.0
    for i, (ti, vi) in enumerate(zip([0.0, 3.0, 6.0], [0.5, 1.5, 1.0], strict=True)):
        window = (t >= ti) & (t < ([3.0, 6.0, 10.1][i]))
        force[window] = vi + (previous - vi) * np.exp(-(t[window] - ti) / tau)
        previous = force[window][-1]
        start = ti
    del start
    got = profile.settling_times(prof, t, force, band, 10.0)
    jumps = [0.5, abs(1.5 - force[t < 3.0][-1]), abs(1.0 - force[t < 6.0][-1])]
    expected = [tau * math.log(j / band) for j in jumps]
    np.testing.assert_allclose(got, expected, atol=2 * dt)
    # a monotone approach first enters the band when it settles
    reached = profile.settling_times(prof, t, force, band, 10.0, reach=True)
    np.testing.assert_allclose(reached, expected, atol=2 * dt)
    overshoot = force + np.where(t > 7.0, 0.2, 0.0)  # leaves the band again after 7 s
    assert profile.settling_times(prof, t, overshoot, band, 10.0)[2] is None
    np.testing.assert_allclose(
        profile.settling_times(prof, t, overshoot, band, 10.0, reach=True)[2],
        expected[2],
        atol=2 * dt,
    )
    assert np.all(np.abs(force - level)[t > 9.0] < band)
    never = profile.settling_times(prof, t, force + 0.2, band, 10.0)
    assert never == [None, None, None]


def test_a_varying_fd_reaches_the_cost_and_the_features():
    prof = profile.steps([0.0, 0.05], [1.0, 1.4])
    task = ft.make_params("circle", 100.0, desired_force=prof)
    assert float(task.desired_force) == 1.0  # the surface is placed for Fd(0)
    state, _ = ft.reset(task)
    infos = []
    for _ in range(80):
        state, obs, cost, _, info = ft.step(task, state, jnp.zeros(2))
        infos.append((float(info.desired_force), float(info.force), float(obs[0]), float(cost)))
    fd, force, e_force, cost = map(np.asarray, zip(*infos, strict=True))
    t = 1e-3 * np.arange(1, 81)
    np.testing.assert_allclose(fd, np.where(t < 0.05, 1.0, 1.4), rtol=1e-6)
    np.testing.assert_allclose(e_force, fd - force, rtol=1e-5, atol=1e-6)
    bt = fb.BlockTask(task, set_point_lookahead=0.1)
    _, feats = fb.reset(bt)
    assert feats.shape == (fb.n_features(0.0, 0.1),) == (12,)
    np.testing.assert_allclose(feats[-4:], [0.0, 0.4, 0.0, 0.0], atol=1e-6)


def test_the_conventional_controller_follows_a_stepped_fd():
    # The damped design (docs/paper-readings.md) holds |eF| near 0.04 N at constant Fd
    # (0.067 N at 300 N/m over 10 s,
    # `armrl evaluate`); on steps 1.0 -> 1.4 -> 0.8 N its mean F over each level's last second
    # must sit on that level, within 0.05 N.
    from armrl.envs.force_tracking import base_controller

    prof = profile.steps([0.0, 3.0, 6.0], [1.0, 1.4, 0.8])
    task = ft.make_params("circle", 300.0, desired_force=prof, contact_loss_grace=0.1)
    bt = fb.BlockTask(task, base_controller("pid"))
    state, _ = fb.reset(bt)

    def body(s, _):
        s, _, _, failed, info = fb.step(bt, s, jnp.zeros(2), 20)
        return s, (info.force, failed)

    _, (force, failed) = jax.jit(lambda s: jax.lax.scan(body, s, None, length=450))(state)
    force, t = np.asarray(force), 0.02 * np.arange(1, 451)
    assert not np.asarray(failed).any()
    for end, level in ((3.0, 1.0), (6.0, 1.4), (9.0, 0.8)):
        window = (t > end - 1.0) & (t <= end)
        assert abs(np.mean(force[window]) - level) < 0.05, (end, level, np.mean(force[window]))


def test_a_one_level_profile_runs_the_constant_task_exactly():
    # The profile path (Fd looked up every step) against the constant path of every preset:
    # the same deterministic trial, so the presets' numbers do not depend on it.
    from conftest import perturbed_actor

    from armrl.experiments import force as ef
    from armrl.learn import td
    from armrl.train import blocks as bf

    for preset in ("force-td", "force-hybrid-pi"):
        flat_config = cfg.load(cfg.ForceConfig, preset)
        held = cfg.load(
            cfg.ForceConfig,
            preset,
            ['task.desired_force={kind="steps", times=[0.0], values=[1.0]}'],
        )
        flat, stepped = ef.force_setup(flat_config, 100.0), ef.force_setup(held, 100.0)
        assert stepped.task.task.force_profile is not None and flat.task.task.force_profile is None
        actor = perturbed_actor(td.init(flat.learner, jax.random.key(0)).actor, 0)
        rows = [
            jax.jit(lambda a, s=s: bf.deterministic_trial(s, a))(actor) for s in (flat, stepped)
        ]
        assert float(rows[0][0]) > 0.3, "a trial this short tests little"
        # the same steps, compiled apart: float32 rounding apart (test_policy.py has the same)
        np.testing.assert_allclose(rows[1], rows[0], rtol=1e-5, atol=1e-6)
