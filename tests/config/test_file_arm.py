"""``[task.arm] model``/``tip``/``q0_deg``: an arm from a file for the task-space plant. Bad
input is one ConfigError naming the field; unset, the fields leave the paper's arm and the
run files as they were; ``control.task_space_loop.from_task`` builds the plant."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from armrl import config
from armrl.config import reading
from armrl.errors import ConfigError

pytest.importorskip("mujoco")

UR5E = str(Path(__file__).resolve().parents[2] / "configs" / "arms" / "ur5e.xml")
HOME = [0.0, -90.0, 90.0, -90.0, -90.0, 0.0]  #: [deg] the UR5e's home posture, tool down
PAPER_FIELDS = ["l1", "l2", "m1", "m2", "m_load", "b1", "b2", "tau_max1", "tau_max2"]


@pytest.mark.parametrize(
    "arm, field, value",
    [
        ({"model": "nope.xml", "tip": "flange"}, "arm.model", "nope.xml"),
        ({"model": UR5E, "tip": "nosuch"}, "arm.tip", "nosuch"),
        ({"model": UR5E, "tip": "dh3"}, "arm.tip", "dh3"),  # a body in the middle of the chain
        ({"model": UR5E}, "arm.tip", None),
        ({"tip": "flange"}, "arm.tip", "flange"),
        ({"model": UR5E, "tip": "flange", "q0_deg": [0.0, 1.0]}, "arm.q0_deg", [0.0, 1.0]),
    ],
)
def test_bad_file_arm_is_one_error_naming_the_field(arm, field, value):
    with pytest.raises(ConfigError) as err:
        reading.load_dict(config.ForceTask, {"arm": arm})
    assert err.value.field == field
    assert err.value.value == value
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    "text, says",
    [("", "empty file"), ("<mujoco><worldbody><body name=", "XML parse error"),
     ('<mujoco><include file="nowhere.xml"/></mujoco>', "nowhere.xml")],
)  # fmt: skip
def test_a_file_mujoco_cannot_compile_is_named_as_the_value(tmp_path, text, says):
    """The value is the file (it was MuJoCo's location, 'the file' or "Element 'include', line
    1"), the location in the message."""
    path = tmp_path / "arm.xml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        reading.load_dict(config.ForceTask, {"arm": {"model": str(path), "tip": "tip"}})
    assert (err.value.field, err.value.value) == ("arm.model", str(path))
    assert "MuJoCo cannot compile it" in str(err.value) and says in str(err.value)
    assert "\n" not in str(err.value)


def test_unset_the_paper_arm_and_its_dump_are_unchanged():
    task = config.ForceTask()
    assert list(task.model_dump()["arm"]) == PAPER_FIELDS
    from armrl.sim.dynamics import ArmParams

    assert task.arm.params() == ArmParams()  # the paper's arm (Sec. 4)


def test_a_two_link_job_refuses_a_file_arm():
    task = reading.load_dict(config.ForceTask, {"arm": {"model": UR5E, "tip": "flange"}})
    with pytest.raises(ConfigError) as err:
        task.params()
    assert err.value.field == "task.arm.model"


@pytest.mark.parametrize("surface", ["line", "bore", "disc"])
def test_from_task_places_the_surface_at_the_desired_force(surface):
    from armrl.control import task_space_loop as loop
    from armrl.sim import arm_plant as ap

    data = {
        "surface": surface,
        "stiffness": 5000.0,
        "desired_force": 10.0,
        "desired_speed": 4.0,
        "arm": {"model": UR5E, "tip": "flange", "q0_deg": HOME},
    }
    task = reading.load_dict(config.ForceTask, data)
    plant, q0, params = loop.from_task(task)
    np.testing.assert_allclose(q0, np.radians(HOME), atol=1e-6)
    assert (params.desired_force, params.desired_speed) == (10.0, pytest.approx(0.04))
    contact = ap.observe(plant, ap.initial_state(plant, q0)).contact
    np.testing.assert_allclose(contact.force, 10.0, rtol=1e-4)


def test_a_bare_arm_file_name_finds_the_shipped_arm_from_any_folder(tmp_path, monkeypatch):
    """``[task.arm] model = "ur5e.xml"`` (the presets') loads from a folder without that file;
    a file of that name in the working folder is the user's and wins."""
    from armrl.sim import arms

    monkeypatch.chdir(tmp_path)
    assert arms.find("ur5e.xml") == arms.SHIPPED / "ur5e.xml"
    loaded = config.load_any("force-hybrid-ur5e")
    assert loaded.task.arm.file_arm().dof == 6
    (tmp_path / "ur5e.xml").write_text("<mujoco/>")
    assert arms.find("ur5e.xml").resolve() == tmp_path / "ur5e.xml"
    assert str(arms.find("nosuch.xml")) == "nosuch.xml"  # as given: load names it missing


@pytest.mark.parametrize("q0, joint", [([0.0, -90.0, 400.0, -90.0, -90.0, 0.0], 3),
                                       ([-361.0, -90.0, 90.0, -90.0, -90.0, 0.0], 1)])  # fmt: skip
def test_a_start_posture_outside_a_joints_range_names_the_joint(q0, joint):
    """ur5e.xml's joints turn +-360 deg, the elbow +-180 (the ``range`` MuJoCo compiles): a
    start outside ends every trial at its first step (a joint limit), so it is refused."""
    from armrl.sim import arms

    low, high = np.degrees(np.asarray(arms.load(UR5E, tip="flange").joint_range[joint - 1]))
    assert not low <= q0[joint - 1] <= high
    with pytest.raises(ConfigError) as err:
        reading.load_dict(config.ForceTask, {"arm": {"model": UR5E, "tip": "flange", "q0_deg": q0}})
    assert err.value.field == "arm.q0_deg" and f"joint {joint} at" in str(err.value)
