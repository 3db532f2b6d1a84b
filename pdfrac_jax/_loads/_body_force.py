"""Body-force loads b(t, x) = sum_l f_l(t) B_l(x), B_l in N/m^3."""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from ._base import AbstractTimeFunction
from ._constant import ConstantInTime


class BodyForce(eqx.Module):
    """A body-force density field B(x) (N/m^3, shape [d, *grid]) scaled by f(t)."""

    field: Float[Array, "dim *grid"]
    time_function: AbstractTimeFunction = ConstantInTime()

    def __call__(self, t):
        return self.field * self.time_function(t)

    def scaled(self, length, time, energy) -> "BodyForce":
        """In units of length (m), time (s) and bond energy (J/m^2): b^ = b L^2 / G."""
        return BodyForce(self.field * length**2 / energy, self.time_function.scaled(time))


def body_force(loads: tuple[BodyForce, ...], t, like: Array) -> Array:
    """b(t) = sum of the loads, zeros shaped like `like` when there are none."""
    total = jnp.zeros_like(like)
    for load in loads:
        total = total + load(t).astype(like.dtype)
    return total
