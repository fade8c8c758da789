"""The rule every config model shares (armrl.config.base): every float finite in float32 (the
simulator's numbers), physical bounds on what has one, and no boolean for a number."""

from __future__ import annotations

import typing

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from armrl import cli
from armrl import config as cfg
from armrl.config.base import FLOAT32_MAX, FLOAT32_TINY
from armrl.errors import ConfigError
from armrl.train.evaluate import task_config


def _float_fields(model, prefix=""):
    """(dotted name, model) of every float field of a model, its sub-models' included."""
    for name, field in model.model_fields.items():
        annotation = field.annotation
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            yield from _float_fields(annotation, f"{prefix}{name}.")
        elif annotation is float or float in typing.get_args(annotation):
            yield f"{prefix}{name}"


_FIELDS = sorted(
    {(m, f) for m in cfg.FAMILIES for f in _float_fields(m)},
    key=lambda mf: (mf[0].__name__, mf[1]),
)
_BAD = st.one_of(
    st.sampled_from([float("nan"), float("inf"), -float("inf"), 1e308, -1e308, 4e38, 1e-300]),
    st.floats(min_value=FLOAT32_MAX * 1.0000001, allow_infinity=True),
    st.floats(max_value=-2e3, allow_infinity=True),
    st.floats(min_value=5e-324, max_value=FLOAT32_TINY / 2),
)


def test_every_family_has_float_fields_to_check():
    assert len(_FIELDS) > 60  # a walk that found none would pass the test below vacuously


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(_FIELDS), _BAD)
def test_a_value_float32_cannot_hold_or_no_physical_one_names_its_field(model_field, value):
    """Huge, infinite, NaN, subnormal-or-smaller and large negative values of every float field
    of every family: a ConfigError naming that field (-2e3 and below: no float field of a
    family takes it, the lowest bound is desired_speed's -1000 cm/s)."""
    model, field = model_field
    data: dict = {}
    node = data
    *parents, leaf = field.split(".")
    for part in parents:
        node = node.setdefault(part, {})
    node[leaf] = value
    try:
        cfg.load_dict(model, data)
    except ConfigError as exc:
        assert exc.field == field and "\n" not in str(exc), (field, str(exc))
        return
    pytest.fail(f"{model.__name__}.{field} = {value!r} was accepted")


@pytest.mark.parametrize(
    "family, override, field",
    [
        ("simulate", "task.stiffness=1e308", "task.stiffness"),
        ("simulate", "task.desired_speed=1e308", "task.desired_speed"),
        ("simulate", "task.q0_deg=[1e308, 0]", "task.q0_deg.0"),
        ("simulate", "task.arm.m1=1e308", "task.arm.m1"),
        ("simulate", "task.arm.l2=1e-300", "task.arm.l2"),
        ("simulate", "task.desired_force=3.5e38", "task.desired_force"),
        ("force", "task.stiffness=[100, 1e308]", "task.stiffness.1"),
        ("force", "unseen_stiffness=[4e38]", "unseen_stiffness.0"),
        ("force", "learner.td_clip=1e-300", "learner.td_clip"),
        (
            "force",
            'task.desired_force={kind="steps", times=[0.0], values=[1e300]}',
            "task.desired_force.steps.values.0",
        ),
        (
            "force",
            'task.desired_speed={kind="sine", offset=0.0, amplitude=1e30, frequency=1.0}',
            "task.desired_speed",
        ),
        (
            "force",
            'task.desired_force={kind="ramp", times=[0.0, 1.0, 1.00000001], values=[1, 2, 3]}',
            "task.desired_force.ramp",
        ),
        ("paper-force", "task.desired_speed=1e308", "task.desired_speed"),
        ("paper-one-link", "load=1e308", "load"),
        ("paper-two-link", "tau_max=[1e308, 30]", "tau_max.0"),
        (
            "tracking",
            'trajectory={kind="move", angle=[1e308], duration=1.0}',
            "trajectory.move.angle.0",
        ),
        (
            "tracking",
            'trajectory={kind="min_jerk", waypoints=[[0], [90]], times=[0, 1e-9]}',
            "trajectory.min_jerk",
        ),
        (
            "tracking",
            'trajectory={kind="waves", amplitudes=[1e30], frequencies=[1], offsets=[0]}',
            "trajectory.waves.amplitudes.0",
        ),
    ],
)
def test_the_probes_name_their_field(family, override, field):
    with pytest.raises(ConfigError) as info:
        cfg.load_any(None, [override], default=family)
    assert info.value.field == field, str(info.value)


@pytest.mark.parametrize(
    "family, override",
    [
        ("force", "seeds=true"),
        ("force", "learner.alpha=true"),
        ("simulate", "task.q0_deg=[true, 0]"),
        ("tracking", "experiment=true"),
        ("paper-force", "trials=false"),
    ],
)
def test_a_boolean_is_not_a_number(family, override):
    field = override.partition("=")[0]
    with pytest.raises(ConfigError, match="a boolean is not a number") as info:
        cfg.load_any(None, [override], default=family)
    assert info.value.field == field


def test_booleans_stay_booleans():
    config = cfg.load_any(None, ["null_control=false", "learner.anneal_alpha=false"], "force")
    assert config.null_control is False and config.learner.anneal_alpha is False


def test_evaluate_stiffness_past_float32_is_refused():
    header = {"task": cfg.ForceTask().model_dump()}
    with pytest.raises(ConfigError) as info:
        task_config(header, ["stiffness=4e38"])
    assert info.value.field == "stiffness"


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--set", "task.stiffness=1e308"],
        ["simulate", "--set", "task.desired_speed=1e308"],
        ["simulate", "--set", "task.q0_deg=[1e308,0]"],
        ["simulate", "--set", "task.arm.m1=1e308"],
        ["train", "--config", "force-td", "--set", "seeds=true", "--set", "simulated_seconds=1"],
        [
            "train",
            "--config",
            "force-td",
            "--set",
            "task.stiffness=1e308",
            "--set",
            "simulated_seconds=1",
            "--set",
            "seeds=1",
        ],
        [
            "train",
            "--config",
            "force-td",
            "--set",
            "task.arm.m1=1e308",
            "--set",
            "simulated_seconds=1",
            "--set",
            "seeds=1",
        ],
        [
            "train",
            "--config",
            "tracking-exp1",
            "--set",
            'trajectory={kind="move", angle=[1e308], duration=1.0}',
            "--set",
            "iterations=1",
            "--set",
            "seeds=1",
            "--set",
            'methods=["pid_x2"]',
            "--set",
            "unseen=[]",
        ],
    ],
)
def test_the_cli_exits_2_before_any_training(tmp_path, capsys, argv):
    out = tmp_path / "never"
    assert cli.main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("armrl: error: ") and "\n" not in err
    assert not out.exists()
