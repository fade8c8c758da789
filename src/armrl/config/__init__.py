"""Typed, validated configuration (TOML files, ``--set key=value`` overrides).

Every model forbids unknown keys and non-finite numbers; a bad value raises ``ConfigError`` with
a one-line message naming the field (dotted path), the value and what is allowed.

The modules: ``base`` (what every model shares), ``profiles`` (set-point profiles, csv rows),
``tasks`` (arm, plant, force-control gains, force task and its training draws, trajectory
tables), ``rl`` (the compiled learners, PPO and SAC, and their force families), ``families``
(each job family's config model and its learners'), ``presets`` (the named presets), ``reading``
(TOML, overrides, validation) and ``writing`` (the resolved TOML of a run).
"""

from armrl.config.base import FieldError
from armrl.config.distribution import DistributionConfig, SuiteConfig
from armrl.config.families import (
    FAMILIES,
    CompensatorConfig,
    ForceConfig,
    ForceTrackingConfig,
    GainTuningConfig,
    OneLinkConfig,
    RandomStepsConfig,
    SimulateConfig,
    SRVLearnerConfig,
    TDLearnerConfig,
    TrackingCaseConfig,
    TrackingConfig,
    TrackingMethod,
    TwoLinkConfig,
    family_model,
)
from armrl.config.presets import PRESETS, config_path, preset_names, preset_path
from armrl.config.profiles import (
    CsvProfile,
    ProfileConfig,
    ProfileField,
    RampProfile,
    SineProfile,
    StepsProfile,
    profile_of,
    profile_range,
    read_csv_rows,
    read_profile_csv,
    set_point,
)
from armrl.config.reading import (
    apply_overrides,
    load,
    load_any,
    load_dict,
    parse_value,
    read_toml,
)
from armrl.config.rl import (
    PPOForceConfig,
    PPOLearnerConfig,
    SACForceConfig,
    SACLearnerConfig,
)
from armrl.config.tasks import (
    ActuatorConfig,
    ArmConfig,
    ContactConfig,
    CsvTrajectory,
    ForceControlConfig,
    ForceTask,
    MinJerkTrajectory,
    MoveTrajectory,
    PaperForceTask,
    PlantConfig,
    Positive,
    SensorConfig,
    Surface,
    TrainingForceTask,
    TrajectoryConfig,
    WavesTrajectory,
    trajectory_joints,
)
from armrl.config.writing import to_toml
from armrl.errors import ConfigError

__all__ = [
    "FAMILIES",
    "PRESETS",
    "ActuatorConfig",
    "ArmConfig",
    "CompensatorConfig",
    "ConfigError",
    "ContactConfig",
    "CsvProfile",
    "CsvTrajectory",
    "DistributionConfig",
    "FieldError",
    "ForceConfig",
    "ForceControlConfig",
    "ForceTask",
    "ForceTrackingConfig",
    "GainTuningConfig",
    "MinJerkTrajectory",
    "MoveTrajectory",
    "OneLinkConfig",
    "PPOForceConfig",
    "PPOLearnerConfig",
    "PaperForceTask",
    "PlantConfig",
    "Positive",
    "ProfileConfig",
    "ProfileField",
    "RampProfile",
    "RandomStepsConfig",
    "SACForceConfig",
    "SACLearnerConfig",
    "SRVLearnerConfig",
    "SensorConfig",
    "SimulateConfig",
    "SineProfile",
    "StepsProfile",
    "SuiteConfig",
    "Surface",
    "TDLearnerConfig",
    "TrackingCaseConfig",
    "TrackingConfig",
    "TrackingMethod",
    "TrainingForceTask",
    "TrajectoryConfig",
    "TwoLinkConfig",
    "WavesTrajectory",
    "apply_overrides",
    "config_path",
    "family_model",
    "load",
    "load_any",
    "load_dict",
    "parse_value",
    "preset_names",
    "preset_path",
    "profile_of",
    "profile_range",
    "read_csv_rows",
    "read_profile_csv",
    "read_toml",
    "set_point",
    "to_toml",
    "trajectory_joints",
]
