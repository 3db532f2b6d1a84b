"""The smooth family J(s) = (1 - s^2)^p."""

import jax.numpy as jnp
from jaxtyping import Array, Float

from .._errors import SceneError
from ._base import AbstractInfluence


class PolynomialInfluence(AbstractInfluence):
    """J(s) = (1 - s^2)^p, p > 0: a smooth family (C^1 at s = 1 for p > 1)."""

    exponent: Float[Array, ""]

    def __init__(self, exponent=2.0):
        try:
            p = float(exponent)
        except TypeError:
            p = None
        if p is not None and not p > 0:
            raise SceneError(
                f"influence.exponent = {p!r} must be positive; J(s) = (1 - s^2)^p "
                "decreases to 0 at s = 1 only for p > 0."
            )
        self.exponent = jnp.asarray(exponent)

    def profile(self, s):
        return jnp.maximum(1.0 - s * s, 0.0) ** self.exponent
