"""Loaded controllers in a real control loop (e.g. 1 kHz): the paper's SRV learner
(``armrl.realtime.srv``, numba fast path in ``srv_kernel``) and any saved policy."""

import hashlib
from pathlib import Path

from armrl.realtime.srv import JaxRealtimeSRV, RealtimeSRV

__all__ = ["JaxRealtimeSRV", "RealtimeSRV", "kernel_sources"]


def kernel_sources(paths: tuple[str, ...]) -> str:
    """The sha256 of the sources of ``paths`` (relative to the ``armrl`` package), in order:
    what a module's ``KERNEL_DIGEST`` records of the files its cached numba kernels use."""
    root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for path in paths:
        digest.update(path.encode() + b"\0" + (root / path).read_bytes())
    return digest.hexdigest()
