"""A trained controller as a file: ``save`` writes one, ``load(PATH)`` gives it back as a
deterministic controller that needs nothing else from its run.

File layout (little-endian, no pickle, the same bytes for the same weights):
``b"ARMRL-POLICY\\n"``, the header's length as 8 bytes, the header as UTF-8 JSON, then the named
arrays back to back. The header says what the policy is (``kind``, the learner's constants, the
feature scaling, the control period, the controller under it, the arm and the task it was
trained on, the armrl version, the seed) and where each array lies; ``sha256`` covers the header
and the arrays, so a damaged file is refused (``ConfigError``, exit status 2 from the CLI).

Kinds: ``td-force``, ``srv-force``, ``ppo-force`` and ``sac-force`` (``armrl.policy.force``:
``act(ForceObservation)``), ``tracking`` (``armrl.policy.tracking``: a PID / PD and its learned
compensator, ``act(TrackingObservation)``). Every policy has ``act(obs) -> torque`` [N·m] with
its own state (``reset()`` starts a run again) and the same as pure JAX functions
``init_state`` / ``step``.
"""

from __future__ import annotations

import hashlib
import json
import math
import struct
from pathlib import Path
from typing import Any

import numpy as np

from armrl.errors import ConfigError
from armrl.policy.force import (
    KINDS as FORCE_KINDS,
)
from armrl.policy.force import (
    OBSERVATION_FIELDS,
    ForceObservation,
    ForcePolicy,
    PolicySpec,
    PolicyState,
    init_state,
    spec_from_header,
    step,
)

MAGIC = b"ARMRL-POLICY\n"
SCHEMA = 1  #: version of the file layout; another version is refused
KINDS = (*FORCE_KINDS, "tracking")

Policy = ForcePolicy  #: the force policy (the kind most runs leave)

__all__ = [
    "KINDS",
    "OBSERVATION_FIELDS",
    "ForceObservation",
    "ForcePolicy",
    "Policy",
    "PolicySpec",
    "PolicyState",
    "init_state",
    "load",
    "save",
    "spec_from_header",
    "step",
    "to_bytes",
]


def _named(weights) -> dict[str, np.ndarray]:
    from armrl.policy import force

    if isinstance(weights, dict):
        return {name: np.asarray(a) for name, a in weights.items()}
    return force.named_arrays(weights)


def _digest(header: dict[str, Any], arrays: list[np.ndarray]) -> str:
    h = hashlib.sha256(json.dumps(header, sort_keys=True).encode())
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def to_bytes(header: dict[str, Any], weights) -> bytes:
    """The file's bytes: the same header and weights always give the same bytes. ``weights``:
    an MLP (force kinds) or a dict of named arrays."""
    named = _named(weights)
    arrays = [np.ascontiguousarray(a, dtype=a.dtype.newbyteorder("<")) for a in named.values()]
    index, offset = [], 0
    for name, a in zip(named, arrays, strict=True):
        index.append({"name": name, "dtype": a.dtype.str, "shape": list(a.shape), "offset": offset})
        offset += a.nbytes
    body = {key: value for key, value in header.items() if key != "sha256"}
    body["format"], body["schema"] = "armrl-policy", SCHEMA
    body["arrays"] = index
    body["sha256"] = _digest(body, arrays)
    text = json.dumps(body, sort_keys=True, allow_nan=False).encode()
    return MAGIC + struct.pack("<Q", len(text)) + text + b"".join(a.tobytes() for a in arrays)


def _build(header: dict[str, Any], arrays: dict[str, np.ndarray]):
    kind = header.get("kind")
    if kind in FORCE_KINDS:
        from armrl.policy import force

        return force.from_arrays(header, arrays)
    if kind == "tracking":
        from armrl.policy import tracking

        return tracking.from_arrays(header, arrays)
    raise ValueError(f"unknown kind {kind!r}")


def save(path: str | Path, header: dict[str, Any], weights) -> Path:
    """Write a policy file atomically (``header``: see the module docstring)."""
    from armrl.runs import atomic_write_bytes

    data = to_bytes(header, weights)
    _build(header, _named(weights))  # a file that cannot be loaded is never written
    return atomic_write_bytes(path, data)


def load(path: str | Path, safety=None):
    """A policy file as its controller; a missing, truncated or corrupted file raises
    ``ConfigError`` naming the file. ``safety``: the limits of the safety layer
    (``armrl.control.safety.SafetyLimits`` or a table of its fields, a per-joint field one
    number or one per joint of the policy's arm; force policies only) that its ``act`` and
    ``step`` apply, and ``armrl.realtime.policy.RealtimePolicy`` (an arm file's policy:
    ``armrl.realtime.arm.load``) with it; none: the policy's torques as they are."""
    name = str(path)
    try:
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        raise ConfigError("policy", name, "file not found") from None
    except OSError as exc:
        raise ConfigError("policy", name, f"cannot read: {exc.strerror}") from None
    if not raw.startswith(MAGIC) or len(raw) < len(MAGIC) + 8:
        raise ConfigError("policy", name, "not an armrl policy file")
    (size,) = struct.unpack("<Q", raw[len(MAGIC) : len(MAGIC) + 8])
    start = len(MAGIC) + 8
    try:
        header = json.loads(raw[start : start + size].decode())
        if header.get("schema") != SCHEMA:
            raise ConfigError(
                "policy", name, f"schema {header.get('schema')!r}; this armrl reads {SCHEMA}"
            )
        data = raw[start + size :]
        arrays = {}
        for entry in header["arrays"]:
            dtype = np.dtype(entry["dtype"])
            lo = entry["offset"]
            hi = lo + math.prod(entry["shape"]) * dtype.itemsize
            if hi > len(data):
                raise ValueError("truncated")
            arrays[entry["name"]] = np.frombuffer(data[lo:hi], dtype).reshape(entry["shape"])
        body = {k: v for k, v in header.items() if k != "sha256"}
        if _digest(body, list(arrays.values())) != header.get("sha256"):
            raise ConfigError("policy", name, "hash mismatch: the file is corrupted")
        built = _build(header, arrays)
    except ConfigError:
        raise
    except (ValueError, KeyError, TypeError, AttributeError, UnicodeDecodeError) as exc:
        raise ConfigError("policy", name, f"truncated or corrupted ({exc})") from None
    if safety is None:
        return built
    if header.get("kind") not in FORCE_KINDS:
        raise ConfigError("safety", name, "the safety layer is for force policies")
    return built.with_safety(safety)
