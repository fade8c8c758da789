"""The task-space controller (armrl.control.task_space) on each shipped arm, in armrl's simulator
(armrl.sim.arm_plant) and in MuJoCo on the same file (armrl.mujoco.arm): mean |F - Fd|,
|V - Vd| and distance from the path over a trial, for a table with a line path, the same
table with a circle path, a table tilted by 17 degrees (the tool axis turns toward its
normal on the 6- and 7-joint arms) and a bore (the tool along its axis).

    python scripts/task_space_trials.py --seconds 2 [--arms ur5e.xml panda.xml] [--no-mujoco]
        [--param kp_orient=10 ...]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from armrl.control import task_space as ts
from armrl.control import task_space_loop as loop
from armrl.sim import arm_plant as ap
from armrl.sim import arms
from armrl.sim import surfaces3d as s3

ARMS = Path(__file__).resolve().parents[1] / "configs" / "arms"
SETUPS = {
    "planar3.xml": ("tip", [0.3, 0.6, 0.6]),
    "ur5e.xml": ("flange", [0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0]),
    "panda.xml": ("flange", [0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4]),
}
PLANAR = ("planar3.xml",)  #: arms that move in their xz-plane only


def surfaces(name: str, tip, stiffness: float) -> dict:
    """The trial surfaces for arm ``name`` with the start tip ``tip`` [m]: a table (push -z) with
    a line path along +x and with a 5 cm circle path (not for a planar arm: the circle leaves
    its plane), a table tilted by 17 degrees, and a bore of 8 cm about the axis normal to a
    planar arm's plane (y) or the vertical (z), the tip pressing outward along +x."""
    place = {"stiffness": stiffness, "desired_force": 10.0}
    found = {"table-line": s3.place_plane(tip, **place)}
    if name not in PLANAR:
        found["table-circle"] = s3.place_plane(tip, path_radius=0.05, **place)
    found["tilted-table"] = s3.place_plane(tip, normal=(0.3, 0.0, -1.0), **place)
    axis = (0.0, 1.0, 0.0) if name in PLANAR else (0.0, 0.0, 1.0)
    found["bore"] = s3.place_cylinder(tip, push=(1.0, 0.0, 0.0), axis=axis, **place)
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--arms", nargs="+", default=list(SETUPS))
    kinds = ["table-line", "table-circle", "tilted-table", "bore"]
    parser.add_argument("--surfaces", nargs="+", default=kinds, choices=kinds)
    parser.add_argument("--stiffness", type=float, default=5000.0, help="[N/m]")
    parser.add_argument("--no-mujoco", action="store_true")
    parser.add_argument("--param", nargs="*", default=[], help="controller gains: NAME=VALUE")
    args = parser.parse_args()
    gains = {k: float(v) for k, v in (item.split("=") for item in args.param)}
    params = ts.TaskSpaceParams()._replace(**gains)
    steps = round(args.seconds / params.dt)
    print(
        f"Fd {params.desired_force} N, Vd {params.desired_speed} m/s, k {args.stiffness} N/m, "
        f"{args.seconds} s, RK4 at 1 ms, {jnp.result_type(float)}"
    )
    print(
        f"{'arm':12} {'surface':13} {'plant':7} {'|F-Fd| N':>9} {'%Fd':>5} {'|V-Vd| mm/s':>11} "
        f"{'%Vd':>5} {'path mm':>8} {'lost':>5} {'axis deg':>7} {'s':>6}"
    )
    for name in args.arms:
        tip, q0 = SETUPS[name]
        arm = arms.load(ARMS / name, tip=tip)
        q0 = jnp.asarray(q0, jnp.result_type(float))
        p = arms.tip_position(arm, q0)
        for kind, surface in surfaces(name, p, args.stiffness).items():
            if kind not in args.surfaces:
                continue
            plant = ap.ArmPlant(arm, surface)
            start = time.perf_counter()
            trace = jax.jit(loop.trial, static_argnums=3)(params, plant, q0, steps)
            traces = [("armrl", jax.block_until_ready(trace), time.perf_counter() - start)]
            if not args.no_mujoco:
                from armrl.mujoco.arm import MujocoArmPlant

                start = time.perf_counter()
                mj = MujocoArmPlant(ARMS / name, tip, plant).trial(params, np.asarray(q0), steps)
                traces.append(("mujoco", mj, time.perf_counter() - start))
            for plant_name, tr, seconds in traces:
                e = loop.tracking_errors(params, tr.force, tr.tangential_velocity, tr.path_error)
                q_end = jnp.asarray(tr.q[-1], q0.dtype)
                tip_end = arms.tip_position(arm, q_end)
                rot, _ = ts.tool_frame(arm, q_end, arms.tip_jacobian(arm, q_end), tip_end)
                _, n_end, _ = s3.contact_frame(surface, tip_end)
                if isinstance(surface, s3.Cylinder):
                    n_end = surface.axis * jnp.sign(jnp.dot(rot[:, 2], surface.axis))
                tilt = float(jnp.degrees(jnp.arccos(jnp.clip(jnp.dot(rot[:, 2], n_end), -1, 1))))
                print(
                    f"{name:12} {kind:13} {plant_name:7} {e.force:9.4f} "
                    f"{100 * e.force / params.desired_force:5.2f} {1e3 * e.speed:11.3f} "
                    f"{100 * e.speed / params.desired_speed:5.2f} {1e3 * e.path:8.4f} "
                    f"{e.contact_lost!s:>5} {tilt:7.2f} {seconds:6.1f}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
