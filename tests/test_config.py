"""Config loading: defaults, TOML files, overrides, round trip, and bad input naming the field."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armrl import config as cfg
from armrl.errors import ConfigError
from armrl.sim.dynamics import ArmParams


def test_defaults_are_paper_values():
    config = cfg.SimulateConfig()
    assert config.task.arm.params() == ArmParams()
    assert config.task.surface == "circle" and config.task.stiffness == 100.0
    assert config.plant.dt == 1e-3
    assert config.task.q0_deg == (45.0, -45.0)


def test_overrides_and_file(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('[task]\nsurface = "line"\nstiffness = 300.0\n[task.arm]\nm_load = 3.0\n')
    config = cfg.load(cfg.SimulateConfig, path, ["task.stiffness=1000", "task.duration=2.5"])
    assert config.task.surface == "line"
    assert config.task.stiffness == 1000.0
    assert config.task.arm.m_load == 3.0
    assert config.task.duration == 2.5


def test_round_trip(tmp_path):
    overrides = [
        "task.arm.tau_max1=150",
        "task.direction=cw",
        'task.desired_force={kind="steps", times=[0.0, 2.0], values=[0.5, 1.5]}',
    ]
    config = cfg.load(cfg.SimulateConfig, None, overrides)
    path = tmp_path / "resolved.toml"
    path.write_text(cfg.to_toml(config))
    assert cfg.load(cfg.SimulateConfig, path) == config
    assert config.task.arm.params().tau_max1 == 150.0
    assert config.task.arm.params().tau_max2 == math.inf


@pytest.mark.parametrize(
    "override, field",
    [
        ("task.arm.m1=-15", "task.arm.m1"),
        ("task.arm.l1=0", "task.arm.l1"),
        ("task.surface=square", "task.surface"),
        ("task.stiffness=nan", "task.stiffness"),
        ("task.radius=-1", "task.radius"),
        ("plant.dt=0", "plant.dt"),
        ("plant.dt=0.5", "plant.dt"),
        ("task.arm.colour=3", "task.arm.colour"),
        ("task.duration=inf", "task.duration"),
        ("nonsense", "--set"),
    ],
)
def test_bad_values_name_the_field(override, field):
    with pytest.raises(ConfigError) as info:
        cfg.load(cfg.SimulateConfig, None, [override])
    message = str(info.value)
    assert message.startswith(field + ":")
    assert "\n" not in message


def test_missing_and_corrupt_files(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        cfg.load(cfg.SimulateConfig, tmp_path / "absent.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[arm\nm1 = ")
    with pytest.raises(ConfigError, match="not valid TOML"):
        cfg.load(cfg.SimulateConfig, bad)


_scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**6), 10**6),
    st.text(max_size=5),
    st.booleans(),
)
_keys = st.sampled_from(
    ["task", "arm", "plant", "surface", "controller", "duration", "q0_deg", "m1", "dt", "zz"]
)
_configs = st.recursive(
    _scalars, lambda inner: st.dictionaries(_keys, inner, max_size=4), max_leaves=12
)


@settings(max_examples=300, deadline=None)
@given(data=st.dictionaries(_keys, _configs, max_size=4))
def test_random_configs_never_raise_anything_but_config_error(data):
    try:
        cfg.SimulateConfig.model_validate(data)
    except Exception:
        with pytest.raises(ConfigError):
            cfg.load_dict(cfg.SimulateConfig, data)


def test_presets_load_and_equal_the_defaults():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "configs"
    presets = {
        "simulate.toml": cfg.SimulateConfig,
        "paper-one-link.toml": cfg.OneLinkConfig,
        "paper-two-link.toml": cfg.TwoLinkConfig,
        "paper-force.toml": cfg.ForceTrackingConfig,
    }
    paper_mode = [p.name for p in root.glob("*.toml") if p.name.startswith(("paper-", "sim"))]
    assert sorted(paper_mode) == sorted(presets)  # the others: tests/test_experiments_learners.py
    for name, model in presets.items():
        assert cfg.load(model, root / name) == model()


def test_presets_are_found_by_name_and_by_path_and_earlier_names_are_not():
    for name in cfg.preset_names():
        assert cfg.config_path(name).resolve() == cfg.config_path(f"configs/{name}.toml").resolve()
        assert cfg.config_path(name) == cfg.preset_path(name)
    for earlier in ("force-tracking", "one-link", "two-link"):  # earlier names: dropped
        with pytest.raises(ConfigError, match="no such preset"):
            cfg.config_path(earlier)
    for name in cfg.preset_names():  # every preset names the job it runs
        config = cfg.load_any(name)
        assert config.family in (
            "paper-force",
            "paper-one-link",
            "paper-two-link",
            "force",
            "force-ppo",
            "force-sac",
            "force-gains",
            "tracking",
        )
    with pytest.raises(ConfigError, match="no such preset"):
        cfg.config_path("force-magic")
    with pytest.raises(ConfigError, match="family"):
        cfg.load_any(None, ["family=quantum"])


def test_an_inverted_training_stiffness_range_is_refused():
    """`train_stiffness_range = [1500, 30]` names the field instead of training on nothing."""
    from armrl.errors import ConfigError

    with pytest.raises(ConfigError) as err:
        cfg.load_any("force-td-randomized", ["train_stiffness_range=[1500.0, 30.0]"])
    assert err.value.field == "train_stiffness_range"
    assert cfg.load_any("force-td-randomized").train_stiffness_range == [30.0, 1500.0]


@pytest.mark.parametrize(
    "preset, scale", [("force-td", "[1.0, 1.0, 1.0]"), ("force-td-planar3", "[1.0]")]
)
def test_a_force_learners_action_scale_has_two_entries(preset, scale):
    """Every force job's action has two entries (the two-link arm's joint torques, or a tip
    force along n and t): another length once trained silently (3 outputs on 2 joints) or
    failed inside the compiled step with a traceback."""
    with pytest.raises(ConfigError) as info:
        cfg.load_any(preset, [f"learner.torque_scale={scale}"])
    assert str(info.value).startswith("learner.torque_scale: got [1.0")
