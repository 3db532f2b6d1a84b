"""The seed's convex-concave bond potential with bounded tensile and compressive asymptotes."""

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from ._base import AbstractPotential, check_positive


class ConvexConcavePotential(AbstractPotential):
    """The seed's general convex-concave profile with bounded asymptotes.

    g'(r) = k r (1 - (r/r^+)^2)^2 for 0 <= r <= r^+ and k r (1 - (r/r^-)^2)^2 for
    r^- <= r <= 0, zero outside; g'' is continuous and vanishes at r^+ and r^-, g is
    constant (C^+ = k (r^+)^2 / 6 in tension, C^- = k (r^-)^2 / 6 in compression)
    beyond them, and the inflection points are r_c = r^+/sqrt(5) and r^-/sqrt(5).

    Parametrised by the small-strain stiffness k = g''(0) (J/m^3) and the two
    asymptotes C^+ and C^- (J/m^2).
    """

    stiffness: Float[Array, ""]
    C_tension: Float[Array, ""]
    C_compression: Float[Array, ""]

    def __init__(self, stiffness, C_tension, C_compression):
        check_positive("potential.stiffness", stiffness, "it is g''(0) in J/m^3.")
        check_positive("potential.C_tension", C_tension, "it is the asymptote C^+ in J/m^2.")
        check_positive(
            "potential.C_compression",
            C_compression,
            "it is the compressive asymptote C^- in J/m^2 (take it large for a stiff compression).",
        )
        self.stiffness = jnp.asarray(stiffness)
        self.C_tension = jnp.asarray(C_tension)
        self.C_compression = jnp.asarray(C_compression)

    def _r_limit(self, r):
        r_plus = jnp.sqrt(6.0 * self.C_tension / self.stiffness)
        r_minus = jnp.sqrt(6.0 * self.C_compression / self.stiffness)
        return jnp.where(r >= 0, r_plus, r_minus)

    def g(self, r):
        r = jnp.asarray(r)
        limit = self._r_limit(r)
        x2 = jnp.minimum((r / limit) ** 2, 1.0)
        return self.stiffness * limit**2 / 6.0 * (1.0 - (1.0 - x2) ** 3)

    def dg(self, r):
        r = jnp.asarray(r)
        x2 = jnp.minimum((r / self._r_limit(r)) ** 2, 1.0)
        return self.stiffness * r * (1.0 - x2) ** 2

    def curvature_at_zero(self):
        return self.stiffness

    @property
    def critical_r(self):
        return jnp.sqrt(6.0 * self.C_tension / self.stiffness / 5.0)

    @property
    def C_plus(self):
        return self.C_tension

    def scaled(self, length, energy):
        return ConvexConcavePotential(
            self.stiffness * length / energy, self.C_tension / energy, self.C_compression / energy
        )

    @classmethod
    def from_stiffness(cls, C_plus, curvature, compression_ratio=10.0, *, dtype=None):
        """Profile with asymptote C^+ (J/m^2), g''(0) = curvature (J/m^3) and C^- = ratio C^+.

        JAX arrays (tracers too) stay in JAX; host numbers are combined in float64 and
        then stored as `dtype`.
        """
        if isinstance(C_plus, jax.Array) or isinstance(curvature, jax.Array):
            return cls(curvature, C_plus, compression_ratio * jnp.asarray(C_plus))
        return cls(
            jnp.asarray(curvature, dtype),
            jnp.asarray(C_plus, dtype),
            jnp.asarray(compression_ratio * float(C_plus), dtype),
        )
