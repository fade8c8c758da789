"""Loaded controllers in a real control loop (e.g. 1 kHz): the paper's SRV learner
(``armrl.realtime.srv``, numba fast path in ``srv_kernel``) and any saved policy."""

from armrl.realtime.srv import JaxRealtimeSRV, RealtimeSRV

__all__ = ["JaxRealtimeSRV", "RealtimeSRV"]
