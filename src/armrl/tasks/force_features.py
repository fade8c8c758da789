"""The force task's learner inputs, defined once: a table of named features.

Every place that feeds a force learner or a force policy (the training engine's control
blocks, ``armrl.tasks.force_blocks``; a saved policy's step, ``armrl.policy.force``; the
Gymnasium envs, on armrl's plant or MuJoCo's) computes its inputs with ``features`` from the
table ``FEATURES`` below; ``n_features`` and ``names`` are read from the same table. The numba
kernel of ``armrl.realtime.policy`` writes the same numbers by hand and is checked against
this table feature by feature (tests/realtime/test_realtime_policy.py).

The rules are written array-API style: ``features(xp, ...)`` runs under ``jax.numpy`` (in
``jit``/``vmap``) and under ``numpy`` (host loops), the same arithmetic in both.

Features (normalised; value = transform(quantity / scale), clipped to ±clip)
    =====================  ==========  =========================  ========  =====
    name                   unit        quantity                   scale     clip
    =====================  ==========  =========================  ========  =====
    force_error            N           eF = Fd - F                1
    speed_error            cm/s        Vd - V                     5
    q1, q2                 rad         theta - theta0             0.5
    dq1, dq2               rad/s       dtheta                     0.3
    normal_velocity        cm/s        v . n, the tip's velocity  1
                                       along the normal, in place
                                       of q and dq with
                                       ``contact_frame``
    force_error_integral   N·s         ∫eF dt over the trial      0.5       5
    speed_error_integral   cm          ∫eV dt over the trial,     2         5
                                       only with
                                       ``speed_integral``
    force_rate             N/s         dF/dt over the last block  force_    5
                                       (asinh of the scaled       rate_
                                       value with                 scale
                                       ``force_rate_asinh``)
    time                   -           exp(-t / time_feature),    1
                                       only with time_feature > 0
    force_set_point        N           Fd - 1                     1
    force_set_point_step   N           Fd(t + h) - Fd(t)          1
    speed_set_point        cm/s        Vd - 5                     5
    speed_set_point_step   cm/s        Vd(t + h) - Vd(t)          5
    =====================  ==========  =========================  ========  =====

The last four only with ``set_point_lookahead`` = h > 0 [s].
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple


class FeatureOptions(NamedTuple):
    """The options that shape the inputs (fields of the same names on ``BlockTask`` and on a
    policy's ``PolicySpec``)."""

    force_rate_scale: float = 20.0  #: [N/s] dF/dt feature scaling
    force_rate_asinh: bool = False  #: dF/dt feature asinh(dF/dt / scale)
    time_feature: float = 0.0  #: [s] > 0: the input exp(-t / this), t the time in the trial
    set_point_lookahead: float = 0.0  #: [s] > 0: Fd, Vd and their change over this horizon
    #: the inputs in the contact frame only: the tip's normal velocity in place of the joints'
    #: angles and rates (an arm of any joint count; ``armrl.sim.arm_plant``)
    contact_frame: bool = False
    #: the input ∫(Vd - V) dt over the trial (the integral a PI speed loop acts on)
    speed_integral: bool = False


_DEFAULTS = FeatureOptions()


def options_of(source: Any) -> FeatureOptions:
    """The ``FeatureOptions`` of anything with fields of those names (a field it lacks: the
    default)."""
    return FeatureOptions(
        *(getattr(source, name, getattr(_DEFAULTS, name)) for name in FeatureOptions._fields)
    )


class Measurements(NamedTuple):
    """What the features are computed from, at one instant."""

    desired_force: Any  #: [N] Fd now
    desired_speed: Any  #: [cm/s] Vd now
    force: Any  #: [N] normal contact force F
    tangential_velocity: Any  #: [m/s] tip velocity along the travel tangent (V / 100)
    q: Any  #: [rad] joint angles (2,)
    q0: Any  #: [rad] the reset angles (2,)
    dq: Any  #: [rad/s] joint rates (2,)
    force_error_integral: Any  #: [N·s] ∫(Fd - F) dt since the trial's start
    force_rate: Any  #: [N/s] dF/dt over the last block
    time: Any  #: [s] since the trial's start
    desired_force_ahead: Any = None  #: [N] Fd(t + h) (set-point features only)
    desired_speed_ahead: Any = None  #: [cm/s] Vd(t + h) (set-point features only)
    normal_velocity: Any = None  #: [m/s] tip velocity along the surface normal (contact frame)
    speed_error_integral: Any = None  #: [cm] ∫(Vd - V) dt since the trial's start


def _always(options: FeatureOptions) -> bool:
    return True


def _with_time(options: FeatureOptions) -> bool:
    return options.time_feature > 0


def _with_set_points(options: FeatureOptions) -> bool:
    return options.set_point_lookahead > 0


def _joint_space(options: FeatureOptions) -> bool:
    return not options.contact_frame


def _contact_frame(options: FeatureOptions) -> bool:
    return options.contact_frame


def _with_speed_integral(options: FeatureOptions) -> bool:
    return options.speed_integral


class Feature(NamedTuple):
    """One learner input, or ``size`` of them (a joint vector): ``transform(quantity / scale)``
    clipped to ±``clip``. A vector feature's inputs are named ``name`` + 1, 2, ..."""

    name: str
    unit: str  #: of ``quantity``
    quantity: Callable[[Any, Measurements, FeatureOptions], Any]  #: (xp, m, options) -> value
    scale: float | str = 1.0  #: a number, or the name of a ``FeatureOptions`` field
    clip: float = math.inf
    enabled: Callable[[FeatureOptions], bool] = _always
    transform: Callable[[Any, Any, FeatureOptions], Any] | None = None  #: (xp, x, options)
    size: int = 1  #: 1: a scalar quantity; n: a vector of n inputs


def _rate_transform(xp, x, options: FeatureOptions):
    return xp.arcsinh(x) if options.force_rate_asinh else x


FEATURES: tuple[Feature, ...] = (
    Feature("force_error", "N", lambda xp, m, o: m.desired_force - m.force),
    Feature(
        "speed_error",
        "cm/s",
        lambda xp, m, o: m.desired_speed - 100.0 * m.tangential_velocity,
        scale=5.0,
    ),
    Feature("q", "rad", lambda xp, m, o: m.q - m.q0, scale=0.5, size=2, enabled=_joint_space),
    Feature("dq", "rad/s", lambda xp, m, o: m.dq, scale=0.3, size=2, enabled=_joint_space),
    Feature(
        "normal_velocity",
        "cm/s",
        lambda xp, m, o: 100.0 * m.normal_velocity,
        enabled=_contact_frame,
    ),
    Feature(
        "force_error_integral",
        "N·s",
        lambda xp, m, o: m.force_error_integral,
        scale=0.5,
        clip=5,
    ),
    Feature(
        "speed_error_integral",
        "cm",
        lambda xp, m, o: m.speed_error_integral,
        scale=2.0,
        clip=5,
        enabled=_with_speed_integral,
    ),
    Feature(
        "force_rate",
        "N/s",
        lambda xp, m, o: m.force_rate,
        scale="force_rate_scale",
        clip=5,
        transform=_rate_transform,
    ),
    Feature("time", "-", lambda xp, m, o: xp.exp(-m.time / o.time_feature), enabled=_with_time),
    Feature(
        "force_set_point",
        "N",
        lambda xp, m, o: m.desired_force - 1.0,
        enabled=_with_set_points,
    ),
    Feature(
        "force_set_point_step",
        "N",
        lambda xp, m, o: m.desired_force_ahead - m.desired_force,
        enabled=_with_set_points,
    ),
    Feature(
        "speed_set_point",
        "cm/s",
        lambda xp, m, o: m.desired_speed - 5.0,
        scale=5.0,
        enabled=_with_set_points,
    ),
    Feature(
        "speed_set_point_step",
        "cm/s",
        lambda xp, m, o: m.desired_speed_ahead - m.desired_speed,
        scale=5.0,
        enabled=_with_set_points,
    ),
)

#: The largest input vector any options give (buffers of the real-time kernel).
MAX_FEATURES = sum(f.size for f in FEATURES)


def active(options: FeatureOptions = FeatureOptions()) -> tuple[Feature, ...]:  # noqa: B008
    """The features these options switch on, in input order."""
    return tuple(f for f in FEATURES if f.enabled(options))


def feature_names(feature: Feature) -> tuple[str, ...]:
    """The names of one feature's inputs: its name, or name1 ... namen for a vector."""
    if feature.size == 1:
        return (feature.name,)
    return tuple(f"{feature.name}{i + 1}" for i in range(feature.size))


def names(options: FeatureOptions = FeatureOptions()) -> tuple[str, ...]:  # noqa: B008
    """The input names, in order."""
    return tuple(n for f in active(options) for n in feature_names(f))


def n_features(options: FeatureOptions = FeatureOptions()) -> int:  # noqa: B008
    """The learner's input size."""
    return sum(f.size for f in active(options))


def uses_set_points_ahead(options: FeatureOptions) -> bool:
    """Whether the features need Fd and Vd ``set_point_lookahead`` seconds ahead."""
    return _with_set_points(options)


def _scaled(xp, feature: Feature, m: Measurements, options: FeatureOptions):
    """``transform(quantity / scale)``, before the clip."""
    x = feature.quantity(xp, m, options)
    scale = getattr(options, feature.scale) if isinstance(feature.scale, str) else feature.scale
    if scale != 1.0:
        x = x / scale
    if feature.transform is not None:
        x = feature.transform(xp, x, options)
    return x


def _clipped(xp, x, clip: float):
    return x if clip == math.inf else xp.clip(x, -clip, clip)


def value(xp, feature: Feature, m: Measurements, options: FeatureOptions):
    """One feature's value (see ``Feature``): a scalar, or shape (size,) for a vector."""
    return _clipped(xp, _scaled(xp, feature, m, options), feature.clip)


def features(xp, m: Measurements, options: FeatureOptions = FeatureOptions()):  # noqa: B008
    """The normalised learner inputs (the module docstring's table), shape (n_features,).

    Evaluated in runs: consecutive scalar features switched on by the same option and sharing a
    clip are stacked and clipped as one vector, a vector feature is one part, and the parts are
    concatenated. The numbers are ``value``'s, feature by feature; the grouping gives the
    compiled programs (XLA fuses, and contracts multiply-adds, by the program's shape) the
    shape they have always had, so trained policies keep their bytes.
    """
    parts = []
    run: list = []
    run_key = None

    def close():
        if run:
            stacked = xp.stack(run) if len(run) > 1 else xp.asarray(run[0])[None]
            parts.append(_clipped(xp, stacked, run_key[1]))
            run.clear()

    for f in active(options):
        x = _scaled(xp, f, m, options)
        if f.size > 1:
            close()
            run_key = None
            parts.append(_clipped(xp, x, f.clip))
            continue
        key = (f.enabled, f.clip)
        if key != run_key:
            close()
            run_key = key
        run.append(x)
    close()
    return xp.concatenate(parts)
