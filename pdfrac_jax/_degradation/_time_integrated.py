"""The seed's time-integrated law (eq. dfs): gamma = h(time integral of the overstretch)."""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._errors import SceneError
from ._base import AbstractDegradation, check_ratio, smooth_cutoff


class TimeIntegratedDegradation(AbstractDegradation):
    """Seed eq. (dfs): gamma = h(int_0^t (r - r^+)^+ dtau / x^D).

    r^+ = onset_ratio * r_c; failure_integral = x^D in m^(1/2) s: the smaller it
    is, the faster a bond overstretched past r^+ fails.
    """

    failure_integral: Float[Array, ""]
    onset_ratio: float = eqx.field(static=True, default=1.0)

    def __init__(self, failure_integral, onset_ratio=1.0):
        if not float(failure_integral) > 0.0:
            raise SceneError(
                f"degradation.failure_integral = {failure_integral!r} must be positive; it is x^D "
                "in m^(1/2) s, the time integral of (r - r^+)^+ at which a bond fails."
            )
        check_ratio("onset_ratio", onset_ratio, 0.0, "degradation starts at onset_ratio*r_c.")
        self.failure_integral = jnp.asarray(failure_integral)
        self.onset_ratio = onset_ratio

    def init_history(self, r):
        return jnp.zeros_like(r)

    def scaled(self, length, time):
        return TimeIntegratedDegradation(
            self.failure_integral / (length**0.5 * time), self.onset_ratio
        )

    def history_unit(self, length, time):
        return length**0.5 * time  # the time integral of r: m^(1/2) s

    def update(self, intact, history, r, r_c, dt):
        history = history + dt * jnp.maximum(r - self.onset_ratio * r_c, 0.0)
        return intact & (history < self.failure_integral), history

    def previous_history(self, history, r, r_c, dt):
        return history - dt * jnp.maximum(r - self.onset_ratio * r_c, 0.0)

    def gamma(self, intact, history, r_c):
        return jnp.where(intact, smooth_cutoff(history / self.failure_integral), 0.0)
