"""The constant influence function J(s) = 1 on the ball."""

import jax.numpy as jnp

from ._base import AbstractInfluence


class ConstantInfluence(AbstractInfluence):
    """J(s) = 1 on the ball (J jumps to 0 at s = 1)."""

    def profile(self, s):
        return jnp.ones_like(s)
