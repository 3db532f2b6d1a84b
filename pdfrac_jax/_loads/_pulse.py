"""A rectangular pulse of the load factor: 1 between start and stop, else 0."""

import jax.numpy as jnp
from jaxtyping import Array, Float

from .._errors import SceneError
from ._base import AbstractTimeFunction


class Pulse(AbstractTimeFunction):
    """f(t) = 1 for start <= t < stop, else 0."""

    start: Float[Array, ""]
    stop: Float[Array, ""]

    def __init__(self, start=0.0, stop=float("inf")):
        if not float(stop) > float(start):
            raise SceneError(
                f"load.time_function: stop = {stop!r} must be later than start = {start!r} (s)."
            )
        self.start = jnp.asarray(start)
        self.stop = jnp.asarray(stop)

    def __call__(self, t):
        return jnp.where((t >= self.start) & (t < self.stop), 1.0, 0.0).astype(t.dtype)

    def scaled(self, time):
        return Pulse(self.start / time, self.stop / time)
