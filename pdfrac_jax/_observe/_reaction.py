"""Reaction forces of prescribed motions as observables."""

import equinox as eqx

from .._conditions import reactions
from ._base import AbstractObservable


class Reaction(AbstractObservable):
    """The force (N/m in 2D) that prescribed motion number `motion` (its index in
    `Simulation.motions`, or its name) exerts on the body, [d] (zero in the axes it does
    not hold); quantity = "displacement" gives the mean displacement of its nodes (m).
    Rigid impactors are numbered after the motions (their centre's displacement)."""

    motion: int | str = eqx.field(static=True)
    quantity: str = eqx.field(static=True, default="force")

    def __check_init__(self):
        if self.quantity not in ("force", "displacement"):
            raise ValueError(f"Reaction(quantity={self.quantity!r}): 'force' or 'displacement'.")

    def index(self, sim) -> int:
        names = [m.name for m in sim.motions] + [d.name for d in sim.impactors]
        if isinstance(self.motion, str):
            if self.motion not in names:
                raise ValueError(f"Reaction({self.motion!r}): the motions are {names}.")
            return names.index(self.motion)
        if not 0 <= self.motion < len(names):
            raise ValueError(f"Reaction({self.motion}): the Simulation has {len(names)} motions.")
        return self.motion

    def __call__(self, sim, state):
        return reactions(sim, state)[self.quantity][self.index(sim)]
