"""The seed's exponential bond potential g(r) = C (1 - exp(-beta r^2))."""

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from ._base import AbstractPotential, check_positive


class ExponentialPotential(AbstractPotential):
    """g(r) = C (1 - exp(-beta r^2)), the potential of the seed's simulations.

    C in J/m^2, beta in 1/m. r_c = 1/sqrt(2 beta); g''(0) = 2 C beta.
    """

    C: Float[Array, ""]
    beta: Float[Array, ""]

    def __init__(self, C, beta):
        check_positive("potential.C", C, "it is the bond energy C = g(inf) in J/m^2.")
        check_positive(
            "potential.beta", beta, "it sets the bond stiffness g''(0) = 2 C beta, in 1/m."
        )
        self.C = jnp.asarray(C)
        self.beta = jnp.asarray(beta)

    def g(self, r):
        return self.C * (1.0 - jnp.exp(-self.beta * r * r))

    def dg(self, r):
        return 2.0 * self.C * self.beta * r * jnp.exp(-self.beta * r * r)

    def g_and_dg(self, r):
        decay = jnp.exp(-self.beta * r * r)  # one exp for both
        return self.C * (1.0 - decay), 2.0 * self.C * self.beta * r * decay

    def curvature_at_zero(self):
        return 2.0 * self.C * self.beta

    @property
    def critical_r(self):
        return 1.0 / jnp.sqrt(2.0 * self.beta)

    @property
    def C_plus(self):
        return self.C

    def scaled(self, length, energy):
        return ExponentialPotential(self.C / energy, self.beta * length)

    @classmethod
    def from_stiffness(cls, C_plus, curvature, *, dtype=None) -> "ExponentialPotential":
        """The exponential potential with asymptote C^+ (J/m^2) and g''(0) = curvature (J/m^3).

        JAX arrays (tracers too) stay in JAX; host numbers are combined in float64 and
        then stored as `dtype` (so a float32 scene rounds beta once).
        """
        if isinstance(C_plus, jax.Array) or isinstance(curvature, jax.Array):
            return cls(C_plus, jnp.asarray(curvature) / (2.0 * jnp.asarray(C_plus)))
        beta = float(curvature) / (2.0 * float(C_plus))
        return cls(jnp.asarray(C_plus, dtype), jnp.asarray(beta, dtype))
