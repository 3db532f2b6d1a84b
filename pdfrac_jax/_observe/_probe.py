"""Node fields at probe points."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._base import AbstractObservable


class Probe(AbstractObservable):
    """Displacement ("u", m) or velocity ("v", m/s) at the nodes nearest to probe points:
    an array [n_points, dim]. Build with `Probe.at(lattice, points, field)`."""

    nodes: tuple[tuple[int, ...], ...] = eqx.field(static=True)
    field: str = eqx.field(static=True, default="u")

    def __check_init__(self):
        if self.field not in ("u", "v"):
            raise ValueError(f"Probe(field={self.field!r}): choose 'u' or 'v'.")

    @classmethod
    def at(cls, lattice, points, field: str = "u") -> "Probe":
        """The probe of `field` at the nodes nearest to `points` ([n, dim], m)."""
        points = np.atleast_2d(np.asarray(points, dtype=np.float64))
        h = float(lattice.spacing)
        index = np.floor((points - np.asarray(lattice.origin)) / h).astype(int)
        index = np.clip(index, 0, np.asarray(lattice.shape) - 1)
        return cls(tuple(tuple(int(i) for i in row) for row in index), field)

    def __call__(self, sim, state):
        values = sim.absolute(getattr(state, self.field), state.time, velocity=self.field == "v")
        index = tuple(jnp.asarray([n[d] for n in self.nodes]) for d in range(values.ndim - 1))
        return values[(slice(None),) + index].T
