"""Any serial arm of hinge and slide joints, read from an MJCF or URDF file, and its dynamics in
JAX: ``load(path, tip=NAME) -> Arm`` (``model``) and the functions of ``dynamics``.

    arm = load("configs/arms/ur5e.xml", tip="flange")
    ddq = forward_dynamics(arm, q, dq, tau)        # q, dq, tau: (..., n)

``armrl.sim.arms.lanes`` has the same functions on states with the batch axis last, (n, B): the
recursions themselves, which the functions here call.
"""

from armrl.sim.arms.dynamics import (
    bias_torques,
    forward_dynamics,
    inverse_dynamics,
    joint_positions,
    kinetic_energy,
    mass_matrix,
    mass_solve,
    passive_torques,
    potential_energy,
    tip_jacobian,
    tip_position,
)
from armrl.sim.arms.model import SHIPPED, Arm, compile_file, find, load

__all__ = [
    "SHIPPED",
    "Arm",
    "bias_torques",
    "compile_file",
    "find",
    "forward_dynamics",
    "inverse_dynamics",
    "joint_positions",
    "kinetic_energy",
    "load",
    "mass_matrix",
    "mass_solve",
    "passive_torques",
    "potential_energy",
    "tip_jacobian",
    "tip_position",
]
