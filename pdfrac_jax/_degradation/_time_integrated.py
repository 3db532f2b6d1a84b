"""The seed's time-integrated law (eq. dfs): gamma = h(time integral of the overstretch)."""

import equinox as eqx
import jax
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
    # The reversible adjoint's forward run: increments rounded to multiples of it (exact
    # sums, undone exactly), and a failed bond's history frozen (its gamma is 0 anyway).
    history_quantum: Float[Array, ""] | None = None
    tangent_once = True  # forward mode: jvp 2.2x faster, checkpointed reverse ~12% slower

    def __init__(self, failure_integral, onset_ratio=1.0, history_quantum=None):
        if not float(failure_integral) > 0.0:
            raise SceneError(
                f"degradation.failure_integral = {failure_integral!r} must be positive; it is x^D "
                "in m^(1/2) s, the time integral of (r - r^+)^+ at which a bond fails."
            )
        check_ratio("onset_ratio", onset_ratio, 0.0, "degradation starts at onset_ratio*r_c.")
        self.failure_integral = jnp.asarray(failure_integral)
        self.onset_ratio = onset_ratio
        self.history_quantum = history_quantum

    def init_history(self, r):
        return jnp.zeros_like(r)

    def scaled(self, length, time):
        return TimeIntegratedDegradation(
            self.failure_integral / (length**0.5 * time), self.onset_ratio, None
        )

    def history_unit(self, length, time):
        return length**0.5 * time  # the time integral of r: m^(1/2) s

    def _increment(self, r, r_c, dt):
        step = dt * jnp.maximum(r - self.onset_ratio * r_c, 0.0)
        if self.history_quantum is None:
            return step
        q = self.history_quantum
        # Rounded in value, the identity in its derivative (the adjoint differentiates
        # the unrounded law).
        return step + jax.lax.stop_gradient(jnp.round(step / q) * q - step)

    def update(self, intact, history, r, r_c, dt):
        grown = history + self._increment(r, r_c, dt)
        ok = intact & (grown < self.failure_integral)
        if self.history_quantum is None:
            return ok, grown
        return ok, jnp.where(ok, grown, history)

    def previous_history(self, intact, history, r, r_c, dt):
        shrunk = history - self._increment(r, r_c, dt)
        if self.history_quantum is None:
            return shrunk
        return jnp.where(intact, shrunk, history)

    def quantized(self, quantum):
        return eqx.tree_at(
            lambda law: law.history_quantum, self, quantum, is_leaf=lambda x: x is None
        )

    def gamma(self, intact, history, r_c):
        return jnp.where(intact, smooth_cutoff(history / self.failure_integral), 0.0)
