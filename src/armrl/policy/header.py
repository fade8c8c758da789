"""Header fields shared by every policy kind: the arm as JSON (an unlimited torque, inf, is
written as null, since JSON has no infinity); an arm from a file as its path, sha256, tip and
joint count, and the check that a policy meets the arm it was trained on."""

from __future__ import annotations

import math
from typing import Any

from armrl.sim.dynamics import ArmParams


def arm_to_json(arm: ArmParams) -> dict[str, Any]:
    return {k: None if v == math.inf else float(v) for k, v in arm._asdict().items()}


def arm_from_json(fields: dict[str, Any]) -> ArmParams:
    return ArmParams(**{k: math.inf if v is None else v for k, v in fields.items()})


def file_sha256(path: str) -> str:
    """The sha256 of a file's bytes (hex)."""
    import hashlib

    from armrl.sim.arms import find

    return hashlib.sha256(find(path).read_bytes()).hexdigest()


def file_arm_to_json(model: str, tip: str, joints: int) -> dict[str, Any]:
    """The header's record of an arm from a file: its path, sha256, tip and joint count."""
    return {"model": str(model), "sha256": file_sha256(model), "tip": tip, "joints": int(joints)}


#: What the refusals of another arm file add: how to judge the policy there all the same.
OTHER_ARM_HINT = (
    "`armrl evaluate RUN --other-arm` judges it there anyway (its inputs and action are in the "
    "contact frame)"
)


def check_file_arm(
    trained: dict[str, Any], model: str | None, joints: int | None, other_arm: bool = False
) -> None:
    """A ``ConfigError`` (exit 2) unless the arm file ``model`` (``joints`` joints) is the one
    the policy was trained on (``trained``: its header's ``arm``): the same joint count and
    the same sha256. With ``other_arm`` any arm file will do: a policy trained on an arm file
    reads the contact frame (eF, eV, v·n, ...) and acts as a tip force along n and t, which
    mean the same on every arm; the paper arm's policies read joint angles and stay refused."""
    from armrl.errors import ConfigError

    if "sha256" not in trained:
        if model is not None:
            raise ConfigError("task.arm.model", model, "this policy was trained on the paper's arm")
        if other_arm:
            raise ConfigError(
                "--other-arm", "set", "this policy reads the paper arm's joints: one arm only"
            )
        return
    if model is None:
        raise ConfigError(
            "task.arm.model", None, f"this policy was trained on the arm file {trained['model']}"
        )
    if other_arm:
        return
    if joints != trained["joints"]:
        raise ConfigError(
            "task.arm.model",
            model,
            f"has {joints} joints; the policy was trained on {trained['joints']} "
            f"({trained['model']}); {OTHER_ARM_HINT}",
        )
    digest = file_sha256(model)
    if digest != trained["sha256"]:
        raise ConfigError(
            "task.arm.model",
            model,
            f"sha256 {digest[:12]}... differs from the trained arm file's "
            f"{trained['sha256'][:12]}... ({trained['model']}); {OTHER_ARM_HINT}",
        )
