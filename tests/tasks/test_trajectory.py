"""Sec. 5 trajectories from the config: each kind against its closed form, the csv spline's
derivatives against an analytic curve, the paper's cases as config data giving the same
samples, bad tables named with exit 2, random tables never crashing the loader, and every
compensator and peer running on a trajectory of the user's."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armrl import cli
from armrl import config as cfg
from armrl.errors import ConfigError
from armrl.tasks import trajectory
from armrl.tasks import trajectory_tracking as tt
from armrl.train import iterations as it

DT = 1e-3
T = np.arange(2500) * DT


def _config(*overrides, preset="tracking-exp1"):
    return cfg.load(cfg.TrackingConfig, preset, list(overrides))


def test_min_jerk_closed_form():
    # theta = a + (b - a)(10 s^3 - 15 s^4 + 6 s^5): the waypoints at rest, the mid-segment
    # point halfway with rate 15/8 (b - a)/T and zero acceleration.
    got = trajectory.min_jerk([[0.0], [90.0], [30.0]], [0.2, 1.2, 2.0], T)
    at = lambda t: round(t / DT)  # noqa: E731
    np.testing.assert_allclose(got.theta[[0, at(0.2), at(1.2), at(2.0), -1], 0], [0, 0, 90, 30, 30])
    np.testing.assert_allclose(got.rate[[at(0.2), at(1.2), at(2.0)], 0], 0.0, atol=1e-9)
    np.testing.assert_allclose(got.theta[at(0.7), 0], 45.0, rtol=1e-12)
    np.testing.assert_allclose(got.rate[at(0.7), 0], 15 / 8 * 90.0 / 1.0, rtol=1e-12)
    np.testing.assert_allclose(got.accel[at(0.7), 0], 0.0, atol=1e-9)
    np.testing.assert_allclose(got.rate[at(1.6), 0], 15 / 8 * -60.0 / 0.8, rtol=1e-12)
    # the derivatives are the curve's: central differences of theta agree to O(dt^2)
    np.testing.assert_allclose(np.gradient(got.theta[:, 0], DT)[1:-1], got.rate[1:-1, 0], atol=0.05)


def test_waves_closed_form():
    got = trajectory.waves([-60.0, 10.0], [0.75, 2.0], [0.0, 5.0], [0.0, 0.3], T)
    w = 2 * math.pi * np.array([0.75, 2.0])
    arg = T[:, None] * w + np.array([0.0, 0.3])
    np.testing.assert_allclose(
        got.theta, np.array([0.0, 5.0]) + np.array([-60.0, 10.0]) * np.cos(arg)
    )
    np.testing.assert_allclose(got.rate, -np.array([-60.0, 10.0]) * w * np.sin(arg))
    np.testing.assert_allclose(got.accel, -np.array([-60.0, 10.0]) * w**2 * np.cos(arg))


def test_csv_spline_and_its_derivatives_follow_an_analytic_curve(tmp_path):
    # 40 rows of theta = 50 sin(2 t) + 10 t over 0-2.5 s; the spline's rate and acceleration
    # against the analytic ones away from the ends (a smoothing spline's ends are free).
    t_rows = np.linspace(0.0, 2.5, 40)
    theta = lambda t: 50 * np.sin(2 * t) + 10 * t  # noqa: E731
    path = tmp_path / "move.csv"
    path.write_text("t, theta\n" + "".join(f"{a}, {theta(a)}\n" for a in t_rows))
    config = _config(f'trajectory={{kind="csv", file="{path}"}}')
    task, _ = it.config_task(config)
    inner = (T > 0.3) & (T < 2.2)
    np.testing.assert_allclose(np.asarray(task.theta_d)[inner, 0], theta(T[inner]), atol=0.02)
    rate = 100 * np.cos(2 * T) + 10
    np.testing.assert_allclose(np.asarray(task.rate_d)[inner, 0], rate[inner], atol=0.5)
    accel = -200 * np.sin(2 * T)
    np.testing.assert_allclose(np.asarray(task.accel_d)[inner, 0], accel[inner], atol=8.0)
    # the learners read these derivatives, not differences of the samples
    d = it.desired(task)
    np.testing.assert_array_equal(np.asarray(d.rate), np.asarray(task.rate_d))
    # the saved config holds the rows: it reloads without the file
    saved = tmp_path / "config.toml"
    saved.write_text(cfg.to_toml(config))
    path.unlink()
    assert cfg.load(cfg.TrackingConfig, saved) == config


def test_the_paper_cases_are_config_data_with_the_same_samples():
    task, _ = it.config_task(_config())
    np.testing.assert_array_equal(task.theta_d, tt.one_link_task().theta_d)  # eqs. 18-19
    assert task.rate_d is None  # eq. 19: the forward difference is its own rate samples
    cases = it.config_cases(_config())
    np.testing.assert_array_equal(
        np.asarray(cases["reversed_move"].theta_d), -np.asarray(task.theta_d)
    )
    assert float(cases["load_0kg"].plant.arm.m_load) == 0.0
    np.testing.assert_array_equal(np.asarray(cases["load_0kg"].theta_d), np.asarray(task.theta_d))
    wave = it.config_cases(_config(preset="tracking-exp2"))["wave_60deg_0.75Hz"]
    expected = -60.0 * np.cos(np.radians(270.0 * np.arange(2000) * DT))
    np.testing.assert_allclose(np.asarray(wave.theta_d), np.stack([expected] * 2, 1), atol=1e-4)
    assert _config().unseen == it.standard_cases(1)


@pytest.mark.parametrize(
    "value, field",
    [
        ('{kind="spiral"}', "trajectory"),
        ('{kind="min_jerk", waypoints=[[0.0], [90.0]], times=[0.0, 0.0]}', "trajectory.min_jerk"),
        ('{kind="min_jerk", waypoints=[[0.0], [90.0]], times=[0.0]}', "trajectory.min_jerk.times"),
        ('{kind="min_jerk", waypoints=[[0.0], [90.0], [9.0]], times=[0.0, 1.0]}',
         "trajectory.min_jerk"),
        ('{kind="waves", amplitudes=[1.0, 2.0], frequencies=[1.0, 1.0], offsets=[0.0, 0.0]}',
         "trajectory"),
        ('{kind="move", angle=[90.0], duration=-1.0}', "trajectory.move.duration"),
        ('{kind="csv", file="no/such.csv"}', "trajectory.csv"),
    ],
)  # fmt: skip
def test_bad_trajectories_name_the_field(value, field):
    with pytest.raises(ConfigError) as info:
        _config(f"trajectory={value}")
    assert str(info.value).startswith(f"{field}: got ")


@pytest.mark.parametrize(
    "rows, message",
    [
        ("0, 1\n0.5, 2\n1, nan\n1.5, 3\n2, 4\n", "non-finite"),
        ("0, 1\n0.5, 2\n1, 3\n", "at least 5"),
        ("0, 1\n0.5, 2\n0.4, 3\n1.5, 3\n2, 4\n", "strictly increasing"),
        ("0, 1\n0.5, 2, 7\n1, 3\n1.5, 3\n2, 4\n", "row 2"),
    ],
)
def test_bad_csv_trajectories_exit_2(tmp_path, capsys, rows, message):
    path = tmp_path / "traj.csv"
    path.write_text(rows)
    out = tmp_path / "never"
    args = ["train", "--config", "tracking-exp1", "--out", str(out)]
    assert cli.main([*args, "--set", f'trajectory={{kind="csv", file="{path}"}}']) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("armrl: error: trajectory.csv:") and message in err
    assert "\n" not in err and not out.exists()


_ANY = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-3, 3),
    st.text(max_size=3),
    st.lists(st.floats(-200, 200), max_size=3),
    st.lists(st.lists(st.floats(-200, 200), max_size=3), max_size=4),
)
_TRAJECTORIES = st.one_of(
    st.sampled_from(["paper", "trained", "spiral"]),
    st.fixed_dictionaries(
        {"kind": st.sampled_from(["move", "min_jerk", "waves", "csv", "x"])},
        optional={k: _ANY for k in ("angle", "duration", "waypoints", "times", "amplitudes",
                                    "frequencies", "offsets", "phases", "file")},
    ),
)  # fmt: skip


@settings(max_examples=150, deadline=None)
@given(
    st.integers(1, 2),
    _TRAJECTORIES,
    st.lists(
        st.fixed_dictionaries(
            {"name": st.text(max_size=3)}, optional={"load": _ANY, "trajectory": _TRAJECTORIES}
        ),
        max_size=2,
    ),
)
def test_random_trajectory_tables_load_or_fail_with_one_config_error(experiment, spec, unseen):
    data = {"family": "tracking", "experiment": experiment, "trajectory": spec, "unseen": unseen}
    try:
        config = cfg.load_dict(cfg.TrackingConfig, data)
    except ConfigError as exc:
        assert "\n" not in str(exc)
        return
    if config.trajectory != "paper" and config.trajectory.kind != "min_jerk":
        return  # sampling them is tested above; min_jerk's times may be any increasing list
    task, _ = it.config_task(config)
    assert task.theta_d.shape == (2500 if experiment == 1 else 2000, experiment)
    assert np.isfinite(np.asarray(task.theta_d)).all()


@pytest.mark.parametrize("name", ["tracking-min-jerk", "tracking-recorded"])
def test_the_example_tasks_load_with_smooth_derivatives(name, monkeypatch):
    root = Path(__file__).resolve().parents[2]
    monkeypatch.chdir(root)  # the csv path is relative to the working folder
    config = cfg.load_any(root / "examples" / "tasks" / f"{name}.toml")
    task, _ = it.config_task(config)
    rate, accel = np.asarray(task.rate_d), np.asarray(task.accel_d)
    # the derivatives are the trajectory's: their running integral gives theta back
    theta = np.asarray(task.theta_d)
    np.testing.assert_allclose(theta[0] + np.cumsum(rate, 0) * DT, theta, atol=0.5)
    np.testing.assert_allclose(rate[0] + np.cumsum(accel, 0) * DT, rate, atol=3.0)
    assert set(it.config_cases(config)) == {c.name for c in config.unseen}


def test_every_method_runs_on_a_min_jerk_trajectory_and_judges_a_csv_case(tmp_path):
    rows = "".join(f"{t:.2f}, {40 * math.sin(3 * t):.6f}\n" for t in np.linspace(0, 2.5, 26))
    (tmp_path / "wave.csv").write_text("t, theta\n" + rows)
    out = tmp_path / "run"
    trajectory_set = (
        'trajectory={kind="min_jerk", waypoints=[[0.0], [90.0], [-30.0]], times=[0.0, 1.0, 2.0]}'
    )
    recorded = f'{{name="recorded", trajectory={{kind="csv", file="{tmp_path / "wave.csv"}"}}}}'
    unseen_set = f'unseen=[{recorded}, {{name="light", load=1.0}}]'
    args = ["train", "--config", "tracking-exp1", "--seeds", "2", "--set", "iterations=2"]
    assert cli.main([*args, "--set", trajectory_set, "--set", unseen_set, "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["unseen_baseline_rms_error_deg"]) == {"recorded", "light"}
    for name in _config().methods:
        entry = summary["methods"][name]
        assert np.isfinite(entry["ratio_per_seed"]).all(), name
        assert set(entry["unseen_ratio"]) == {"recorded", "light"}, name
    # a saved policy is judged on the run's own cases, trained and unseen
    assert cli.main(["evaluate", str(out), "--set", "case=recorded"]) == 0
    judged = json.loads((out / "evaluations" / "case-recorded.json").read_text())
    fel = judged["groups"]["fel"]
    expected = summary["methods"]["fel"]["unseen_ratio"]["recorded"][0]["mean"]
    np.testing.assert_allclose(fel["ratio_mean"][0], expected, rtol=1e-4)
