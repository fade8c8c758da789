"""MuJoCo's surfaces against armrl's: the static force law F = k d, and the start in contact."""

from __future__ import annotations

import numpy as np
import pytest

from armrl.sim.dynamics import ArmParams
from armrl.sim.plants import TwoLinkPlant
from armrl.tasks import force_tracking as ft

pytest.importorskip("mujoco")

from armrl.mujoco.plant import MujocoArm


@pytest.mark.parametrize("path", ["circle", "line", "disc"])
@pytest.mark.parametrize("stiffness", [30.0, 100.0, 1000.0])
def test_static_contact_force_is_k_times_penetration(path, stiffness):
    """The arm pushes with 2 N along the push direction until it stands still; the force the
    tip reads is k times its penetration within 1% (the constraint's own compliance)."""
    plant = TwoLinkPlant(arm=ArmParams(b1=60.0, b2=60.0), integrator="rk4")
    task = ft.make_params(path, stiffness=stiffness, plant=plant)
    arm = MujocoArm(task.plant)
    arm.reset(np.asarray(task.q0))
    for _ in range(8_000):
        reading = arm.reading()
        arm.step(arm.tip_jacobian().T @ (2.0 * reading.normal))
    reading = arm.reading()
    assert np.abs(arm.dq).max() < 5e-3
    assert reading.force > 1.0
    assert abs(reading.force - stiffness * reading.penetration) <= 0.01 * reading.force


def test_the_start_is_in_contact_at_the_desired_force():
    """Reset presses the surface by the start penetration: the sensor reads Fd = 1 N at t = 0,
    as on armrl's surface."""
    for path in ("circle", "line", "disc"):
        task = ft.make_params(path, stiffness=100.0, plant=TwoLinkPlant(integrator="rk4"))
        arm = MujocoArm(task.plant)
        arm.reset(np.asarray(task.q0))
        assert arm.reading().force == pytest.approx(1.0, rel=2e-2), path
