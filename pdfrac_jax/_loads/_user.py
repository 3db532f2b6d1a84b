"""A load factor given as a user's traceable callable."""

from collections.abc import Callable

import equinox as eqx
import jax.numpy as jnp

from ._base import AbstractTimeFunction


class UserTimeFunction(AbstractTimeFunction):
    """A user callable t -> f(t); it must be traceable by JAX (use jnp, no host calls)."""

    function: Callable = eqx.field(static=True)

    def __call__(self, t):
        return jnp.asarray(self.function(t), dtype=t.dtype)

    def scaled(self, time):
        f = self.function
        return UserTimeFunction(lambda t: f(time * t))
