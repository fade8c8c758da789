"""sin and cos as plain arithmetic, so that XLA vectorises the loops that use them.

XLA's CPU backend evaluates ``jnp.sin``/``jnp.cos`` one element at a time (a call per element),
and a fused loop that contains one is not vectorised at all: the batched RK4 step with contact
evaluates 16 of them per arm and runs several times slower than the same arithmetic without them
(docs/benchmarks.md). ``sincos`` computes both from one range reduction and two short
polynomials (Cephes' ``sin``/``cos`` for float64 and ``sinf``/``cosf`` for float32, whose error
is within about one unit in the last place of the true value), using only multiplies, adds and
selects, which vectorise.

    x = j pi/2 + r,  j = round(2x/pi),  |r| <= pi/4   (Cody-Waite: pi/2 in three parts)
    sin r = r + r z P(z),  cos r = 1 - z/2 + z^2 Q(z),  z = r^2
    (sin x, cos x) = (sin r, cos r) rotated by the quadrant j mod 4

The reduction is exact for |x| below about 1e5 rad in float32 and 1e9 rad in float64 (and the
quadrant count fits int32); joint angles are far inside that. A non-finite x gives NaN, as
``jnp.sin`` does. The derivative is defined exactly (d sin = cos dx, d cos = -sin dx), not by
differentiating the polynomials.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
from jax import Array

#: x -> (sin x, cos x), elementwise.
SinCos = Callable[[Array], tuple[Array, Array]]

# pi/2 = A + B + C: A and B have few significant bits, so j*A and j*B are exact products.
_PIO2_64 = (1.57079625129699707031e0, 7.54978941586159635336e-8, 5.39030285815811905290e-15)
_PIO2_32 = (1.5703125, 4.837512969970703125e-4, 7.54978995489188216e-8)
# Cephes sin.c / cos.c (float64) and sinf.c / cosf.c (float32), highest power first.
_SIN_64 = (
    1.58962301576546568060e-10,
    -2.50507477628578072866e-8,
    2.75573136213857245213e-6,
    -1.98412698295895385996e-4,
    8.33333333332211858878e-3,
    -1.66666666666666307295e-1,
)
_COS_64 = (
    -1.13585365213876817300e-11,
    2.08757008419747316778e-9,
    -2.75573141792967388112e-7,
    2.48015872888517045348e-5,
    -1.38888888888730564116e-3,
    4.16666666666665929218e-2,
)
_SIN_32 = (-1.9515295891e-4, 8.3321608736e-3, -1.6666654611e-1)
_COS_32 = (2.443315711809948e-5, -1.388731625493765e-3, 4.166664568298827e-2)


def _horner(z: Array, coefficients: tuple[float, ...]) -> Array:
    acc = jnp.full_like(z, coefficients[0])
    for c in coefficients[1:]:
        acc = acc * z + c
    return acc


@jax.custom_jvp
def sincos(x: Array) -> tuple[Array, Array]:
    """(sin x, cos x) of a float array, elementwise, in x's dtype."""
    x = jnp.asarray(x, dtype=jnp.result_type(x, float))
    wide = x.dtype == jnp.float64
    a, b, c = _PIO2_64 if wide else _PIO2_32
    j = jnp.round(x * (2.0 / jnp.pi))
    r = ((x - j * a) - j * b) - j * c
    z = r * r
    sin_r = r + r * z * _horner(z, _SIN_64 if wide else _SIN_32)
    cos_r = 1.0 - 0.5 * z + z * z * _horner(z, _COS_64 if wide else _COS_32)
    n = j.astype(jnp.int32)
    odd = (n & 1) == 1
    # Quadrant n mod 4 = 0, 1, 2, 3: sin x = s, c, -s, -c and cos x = c, -s, -c, s.
    sin_sign = (1 - (n & 2)).astype(x.dtype)
    cos_sign = (1 - ((n + 1) & 2)).astype(x.dtype)
    return jnp.where(odd, cos_r, sin_r) * sin_sign, jnp.where(odd, sin_r, cos_r) * cos_sign


@sincos.defjvp
def _sincos_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    s, c = sincos(x)
    return (s, c), (c * dx, -s * dx)


def xla_sincos(x: Array) -> tuple[Array, Array]:
    """(sin x, cos x) through XLA's own ``sin``/``cos`` (evaluated per element on the CPU)."""
    return jnp.sin(x), jnp.cos(x)


#: The sin/cos a plant may use, by name (``TwoLinkPlant.trig``).
SINCOS = {"xla": xla_sincos, "polynomial": sincos}
