"""A linear ramp of the load factor up to 1."""

import jax.numpy as jnp
from jaxtyping import Array, Float

from .._errors import SceneError
from ._base import AbstractTimeFunction


class Ramp(AbstractTimeFunction):
    """f(t) = t / duration for t < duration, then 1."""

    duration: Float[Array, ""]

    def __init__(self, duration):
        if not float(duration) > 0:
            raise SceneError(f"load.time_function.duration = {duration!r} must be positive (s).")
        self.duration = jnp.asarray(duration)

    def __call__(self, t):
        return jnp.clip(t / self.duration, 0.0, 1.0)

    def scaled(self, time):
        return Ramp(self.duration / time)
