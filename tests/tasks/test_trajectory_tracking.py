"""Section 5 tasks and experiments: trajectories, eq. 20, the PID/PD numbers of
docs/paper-readings.md ("Section 5 experiments"), smoke runs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from armrl import cli
from armrl.control.joint import paper_pd, paper_pid
from armrl.tasks import trajectory_tracking as tt
from armrl.tasks.trajectory_tracking import rms
from armrl.train.srv_tracking import run_alone


def test_one_link_trajectory_integrates_to_180_degrees():
    theta = tt.one_link_trajectory(2500, 1e-3)[:, 0]
    assert theta[0] == 0.0
    assert theta[-1] == pytest.approx(180.0, abs=1e-9)
    assert theta[1500] == pytest.approx(180.0, abs=1e-9)  # at rest from 1.5 s
    rate = np.diff(theta) / 1e-3
    assert rate.max() == pytest.approx(180.0, abs=0.5)  # peak 180 °/s (eq. 18)


def test_two_link_trajectory_is_eq23():
    theta = tt.two_link_trajectory(2001, 1e-3)
    np.testing.assert_allclose(theta[[0, 500, 1000, 2000], 0], [-90.0, 0.0, 90.0, -90.0], atol=1e-9)
    np.testing.assert_array_equal(theta[:, 0], theta[:, 1])


def test_eq20_cost():
    np.testing.assert_allclose(tt.tracking_cost(np.array([0.75])), 0.5)
    np.testing.assert_allclose(tt.tracking_cost(np.array([-3.0])), 1.0)
    np.testing.assert_allclose(tt.tracking_cost(np.array([0.75, 3.0])), 0.75)


@pytest.mark.parametrize(
    "task, ctrl, expected",
    [
        (tt.one_link_task(load=0.0), paper_pid(), [0.87]),
        (tt.one_link_task(load=3.0), paper_pid(), [1.27]),
        (tt.two_link_task(noise_torque=False), paper_pd(), [1.73, 3.04]),
        (tt.two_link_task(noise_torque=True), paper_pd(), [1.81, 3.22]),
    ],
)
def test_controller_alone_matches_spec(task, ctrl, expected):
    """docs/paper-readings.md, "Section 5 experiments": PID 0.87° / 1.27° RMS without /
    with load; PD (1.73°, 3.04°) undisturbed,
    (1.81°, 3.22°) disturbed. We measure within 2% (differences in unstated sampling details)."""
    trace = run_alone(task, ctrl)
    np.testing.assert_allclose(rms(trace.e), expected, rtol=0.02)


def test_load_makes_exp1_ring():
    """docs/paper-readings.md, "Experiment 1": with the 3 kg load PID alone rings at about
    2.8 Hz."""
    e = np.asarray(run_alone(tt.one_link_task(3.0), paper_pid()).e[:, 0])
    tail = e[1500:] - e[1500:].mean()
    spectrum = np.abs(np.fft.rfft(tail * np.hanning(tail.size), n=8192))
    freq = np.fft.rfftfreq(8192, 1e-3)[np.argmax(spectrum)]
    assert freq == pytest.approx(2.8, abs=0.4)


@pytest.mark.parametrize("command", ["one-link", "two-link"])
def test_section5_commands_smoke(tmp_path, command):
    out = tmp_path / command
    # 2 seeds x 2 iterations: the report test's shape, so the two share their compiled learners
    assert cli.main([command, "--seeds", "2", "--iterations", "2", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    n = 1 if command == "one-link" else 2
    for seed in summary["seeds"].values():
        assert np.shape(seed["rms_error_deg"]) == (2, n)
        assert np.shape(seed["max_error_deg"]) == (2, n)
        for key in (
            "baseline_rms_error_deg",
            "baseline_no_disturbance_rms_error_deg",
            "null_control_rms_error_deg",
            "final_rms_error_deg",
        ):
            assert len(seed[key]) == n and all(np.isfinite(seed[key]))
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs and all((out / p).read_bytes()[:4] == b"\x89PNG" for p in pngs)


def test_same_seed_same_numbers(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for out in (a, b):
        assert cli.main(["one-link", "--seeds", "2", "--iterations", "2", "--out", str(out)]) == 0
    sa, sb = (json.loads((p / "summary.json").read_text())["seeds"] for p in (a, b))
    assert sa == sb


def test_bad_iterations_exit_2(tmp_path, capsys):
    assert cli.main(["two-link", "--iterations", "0", "--out", str(tmp_path / "x")]) == 2
    assert capsys.readouterr().err.startswith("armrl: error: iterations:")


def test_config_fields_reach_the_plant(tmp_path):
    """--set changes an assumption (friction) and the resolved config is saved with the run."""
    out = tmp_path / "f"
    args = ["one-link", "--seeds", "2", "--iterations", "1", "--set", "friction=4.0"]
    assert cli.main([*args, "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert "friction = 4.0" in (out / "config.toml").read_text()
    default = tt.one_link_task(load=3.0)
    trace = run_alone(default, paper_pid())
    assert summary["seeds"]["0"]["baseline_rms_error_deg"][0] != pytest.approx(
        float(rms(trace.e)[0]), rel=1e-3
    )


def test_compensator_scale_must_match_joints(tmp_path, capsys):
    code = cli.main(["two-link", "--set", "compensator.scale=[1.0]", "--out", str(tmp_path / "x")])
    assert code == 2
    assert capsys.readouterr().err.startswith("armrl: error: compensator.scale:")
