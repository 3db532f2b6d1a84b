"""Damage as observables: its integral, and a smooth measure of crack extent."""

import equinox as eqx
import jax
import jax.numpy as jnp

from .._model import node_damage
from ._base import AbstractObservable


class DamageIntegral(AbstractObservable):
    """The integral of node damage over the body (m^2 in 2D)."""

    def __call__(self, sim, state):
        d = node_damage(sim.model, sim.lattice, state.intact, state.history)
        return jnp.sum(d) * sim.lattice.node_volume()


class CrackExtent(AbstractObservable):
    """A smooth crack length (m in 2D): the area of nodes whose damage exceeds
    `threshold` (a logistic step of width `width` in damage), divided by the width of a
    crack's damaged band (`band` node spacings; 2 for the grid cracks of the seed's
    plates, where the nodes on both sides of a crack lose ~0.45 of their bond weight)."""

    threshold: float = eqx.field(static=True, default=0.3)
    width: float = eqx.field(static=True, default=0.05)
    band: float = eqx.field(static=True, default=2.0)

    def __call__(self, sim, state):
        d = node_damage(sim.model, sim.lattice, state.intact, state.history)
        cracked = jax.nn.sigmoid((d - self.threshold) / self.width)
        h = sim.lattice.spacing
        cracked = jnp.where(sim.lattice.material, cracked, 0.0)
        return jnp.sum(cracked) * sim.lattice.node_volume() / (self.band * h)
