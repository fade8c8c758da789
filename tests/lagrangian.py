"""An independent derivation of the point-mass two-link arm, by sympy, from its Lagrangian.

Nothing here imports armrl: positions of the two point masses -> kinetic energy -> M(q) by
Hessian, Coriolis/centrifugal torques by the Christoffel symbols, then numpy functions by
lambdify. Used by the tests as the reference for eqs. (13)-(15).
"""

from __future__ import annotations

import functools

import numpy as np
import sympy as sp


@functools.cache
def derive():
    q1, q2, dq1, dq2 = sp.symbols("q1 q2 dq1 dq2", real=True)
    l1, l2, m1, m2 = sp.symbols("l1 l2 m1 m2", positive=True)
    q, dq = sp.Matrix([q1, q2]), sp.Matrix([dq1, dq2])
    elbow = sp.Matrix([l1 * sp.cos(q1), l1 * sp.sin(q1)])
    tip = elbow + sp.Matrix([l2 * sp.cos(q1 + q2), l2 * sp.sin(q1 + q2)])
    v_elbow, v_tip = elbow.jacobian(q) * dq, tip.jacobian(q) * dq
    kinetic = sp.Rational(1, 2) * (m1 * v_elbow.dot(v_elbow) + m2 * v_tip.dot(v_tip))
    mass = sp.simplify(sp.hessian(kinetic, dq))
    bias = sp.zeros(2, 1)
    for i in range(2):
        for j in range(2):
            for k in range(2):
                christoffel = sp.Rational(1, 2) * (
                    sp.diff(mass[i, j], q[k])
                    + sp.diff(mass[i, k], q[j])
                    - sp.diff(mass[j, k], q[i])
                )
                bias[i] += christoffel * dq[j] * dq[k]
    bias = sp.simplify(bias)
    jac = tip.jacobian(q)
    jac_dot = sp.Matrix(2, 2, lambda i, j: sum(sp.diff(jac[i, j], q[k]) * dq[k] for k in range(2)))
    args = (q1, q2, dq1, dq2, l1, l2, m1, m2)
    make = functools.partial(sp.lambdify, args, modules="numpy")
    return {
        "mass": make(mass),
        "bias": make(bias),
        "tip": make(tip),
        "jacobian": make(jac),
        "jacobian_dot": make(jac_dot),
        "kinetic": make(kinetic),
    }


def evaluate(name: str, q, dq, l1=0.4, l2=0.3, m1=15.0, m2=3.0) -> np.ndarray:
    """Evaluate one derived quantity at a single state (float64)."""
    fn = derive()[name]
    return np.asarray(fn(q[0], q[1], dq[0], dq[1], l1, l2, m1, m2), dtype=np.float64)
