"""Penalty contact on the stencil: pairs whose bond is broken or cut repel on approach.

A pair of nodes x, y = x + xi within the horizon whose bond does not carry force
(broken, degraded, or cut by a pre-crack; both nodes in the body) touches when its
distance falls below the contact radius R. To first order in u, as the model's strain
is, the distance is L (1 + S) with S the two-point strain, so the pair touches for
r = sqrt(L) S below r_on = (min(R, L) - L) / sqrt(L) <= 0, and its contact energy is a
bond potential of its own (Peridigm's and PeriLab's penalty spring, written in r):

  phi(r) = kappa g''(0) min(r - r_on, 0)^2 / 2,   weighted (1 - gamma) like g by gamma,

so the contact force is the bond force's expression with (1 - gamma) phi' in place of
gamma g': the same stencil pass, no neighbour search, and its energy enters E. The laws
degrade bonds in tension (r > 0, where phi = 0), so a fading bond releases its own
energy only and the balance needs no contact term in the released energy. Its
curvature kappa g''(0) is at most the intact bond's largest (kappa <= 1), so the lattice's
stability limit still holds.

Defaults: R = h (the grid spacing: nearest pairs across a closed crack touch at their
rest distance and repel on any approach; longer pairs once closer than h), kappa = 1 (a
closed face of nearest pairs as stiff in compression as the intact bonds it replaces).
Pairs that move apart farther than the horizon are not seen again: contact between
parts that travel more than the horizon against each other needs a search.
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._errors import SceneError


class PenaltyContact(eqx.Module):
    """Repulsion between unbonded nodes closer than `radius` (m); `stiffness` is kappa,
    the penalty's curvature as a fraction of the bond stiffness g''(0), in (0, 1]."""

    radius: Float[Array, ""]
    stiffness: Float[Array, ""]

    def __check_init__(self):
        try:
            radius, kappa = float(self.radius), float(self.stiffness)
        except TypeError:  # traced: checked where it was built
            return
        if not radius > 0:
            raise SceneError(f"contact.radius = {radius!r} must be positive (m), e.g. the spacing.")
        if not 0 < kappa <= 1:
            raise SceneError(
                f"contact.stiffness = {kappa!r} must lie in (0, 1]: the penalty's curvature "
                "over g''(0); above 1 the lattice's stability limit no longer holds."
            )

    def onset(self, lattice) -> Float[Array, " bonds"]:
        """r_on per half offset: the two-point strain at which the pair touches (<= 0)."""
        L = lattice.bond_lengths()
        return (jnp.minimum(self.radius.astype(L.dtype), L) - L) / jnp.sqrt(L)

    def overlap(self, r, onset):
        return jnp.minimum(r - onset, 0.0)

    def _weighted_curvature(self, potential, gamma, in_body):
        """(1 - gamma) kappa g''(0) on pairs in the body, 0 elsewhere."""
        weight = jnp.where(in_body, 1.0 - gamma, 0.0)
        return weight * self.stiffness.astype(gamma.dtype) * potential.curvature_at_zero()

    def slope(self, potential, r, onset, gamma, in_body):
        """(1 - gamma) phi'(r) on pairs in the body (`in_body`: both nodes in it)."""
        return self._weighted_curvature(potential, gamma, in_body) * self.overlap(r, onset)

    def energy(self, potential, r, onset, gamma, in_body):
        """(1 - gamma) phi(r) on pairs in the body."""
        return (
            0.5 * self._weighted_curvature(potential, gamma, in_body) * self.overlap(r, onset) ** 2
        )

    def scaled(self, length) -> "PenaltyContact":
        """The same contact with lengths in units of `length` (kappa has none)."""
        return PenaltyContact(self.radius / length, self.stiffness)
