"""The two-parameter family J(s) = (1 - s^a)^b that the lattice calibration fits."""

import jax.numpy as jnp
from jaxtyping import Array, Float

from .._errors import SceneError
from ._base import AbstractInfluence


class PowerInfluence(AbstractInfluence):
    """J(s) = (1 - s^a)^b with a, b > 0: positive, decreasing, zero at s = 1 (a = b = 1: 1 - s).

    The two-parameter family the lattice calibration fits.
    """

    a: Float[Array, ""]
    b: Float[Array, ""]

    def __init__(self, a=1.0, b=1.0):
        for name, value in (("a", a), ("b", b)):
            try:
                v = float(value)
            except TypeError:
                continue
            if not v > 0:
                raise SceneError(
                    f"influence exponent {name} = {v!r} must be positive; J(s) = (1 - s^a)^b "
                    "is decreasing with J(1) = 0 only for a, b > 0."
                )
        self.a = jnp.asarray(a)
        self.b = jnp.asarray(b)

    def profile(self, s):
        return jnp.maximum(1.0 - s**self.a, 0.0) ** self.b
