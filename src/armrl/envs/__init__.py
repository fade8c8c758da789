"""Gymnasium environments for every armrl task; importing this module registers them.

=============================  ===================================================
id                             task
=============================  ===================================================
``armrl/ForceTracking-v0``     force/velocity tracking on a surface (paper Sec. 4)
``armrl/OneLinkTracking-v0``   compensator around the PID, one link (Sec. 5.1)
``armrl/TwoLinkTracking-v0``   compensator around the PD, two links (Sec. 5.2)
``armrl/MujocoForceTracking-v0``  ForceTracking-v0 simulated by MuJoCo (``armrl[mujoco]``)
=============================  ===================================================

``gymnasium.make(id, **kwargs)`` gives the stateful env, ``gymnasium.make_vec(id, n)`` a
vmapped vector env, and ``*FuncEnv`` classes the pure functional form (jit/vmap).

Process workers (``AsyncVectorEnv``, SB3's ``SubprocVecEnv``) must start with "spawn" or
"forkserver": ``AsyncVectorEnv(fns, context="spawn")``, ``make_vec(id, n,
vectorization_mode="async", vector_kwargs={"context": "spawn"})``. A worker forked after JAX
started (Linux's default) would deadlock; armrl's envs detect it, print one line naming this fix
and exit, so the parent fails within a second (``armrl.forksafety``). The vmapped ``make_vec``
is the fast path and needs no workers.

Without importing this module first, name it in the id: ``gymnasium.make(
"armrl.envs:armrl/ForceTracking-v0")``. The package also declares a ``gymnasium.envs`` entry
point, but Gymnasium 1.x no longer loads those.
"""

from __future__ import annotations

import gymnasium

from armrl.envs.force_tracking import ForceTrackingEnv, ForceTrackingFuncEnv
from armrl.envs.tracking import OneLinkTrackingEnv, TrackingFuncEnv, TwoLinkTrackingEnv

__all__ = [
    "ENV_IDS",
    "ForceTrackingEnv",
    "ForceTrackingFuncEnv",
    "OneLinkTrackingEnv",
    "TrackingFuncEnv",
    "TwoLinkTrackingEnv",
    "register_envs",
]

ENV_IDS = ("armrl/ForceTracking-v0", "armrl/OneLinkTracking-v0", "armrl/TwoLinkTracking-v0")
MUJOCO_ENV_ID = "armrl/MujocoForceTracking-v0"

_SPECS = {
    "armrl/ForceTracking-v0": ("force_tracking:ForceTrackingEnv", "ForceTrackingVectorEnv", 500),
    "armrl/OneLinkTracking-v0": ("tracking:OneLinkTrackingEnv", "OneLinkTrackingVectorEnv", 250),
    "armrl/TwoLinkTracking-v0": ("tracking:TwoLinkTrackingEnv", "TwoLinkTrackingVectorEnv", 200),
}


def register_envs() -> None:
    """Register armrl's ids with Gymnasium (idempotent; also the ``gymnasium.envs`` entry point)."""
    for env_id, (entry, vector, steps) in _SPECS.items():
        if env_id in gymnasium.registry:
            continue
        module = entry.split(":")[0]
        gymnasium.register(
            id=env_id,
            entry_point=f"armrl.envs.{entry}",
            vector_entry_point=f"armrl.envs.{module}:{vector}",
            max_episode_steps=steps,
        )
    if MUJOCO_ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=MUJOCO_ENV_ID,
            entry_point="armrl.envs.mujoco_force:MujocoForceTrackingEnv",
            max_episode_steps=500,
        )


register_envs()
