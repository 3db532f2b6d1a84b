"""Energies as observables."""

import equinox as eqx

from .._stepper import energies
from ._base import AbstractObservable


class Energy(AbstractObservable):
    """One energy of the state (J/m in 2D): "kinetic", "elastic", "damage",
    "external_work" or "residual" (see `pdfrac_jax.energies`)."""

    name: str = eqx.field(static=True)

    def __check_init__(self):
        allowed = ("kinetic", "elastic", "damage", "external_work", "residual")
        if self.name not in allowed:
            raise ValueError(f"Energy(name={self.name!r}): choose one of {allowed}.")

    def __call__(self, sim, state):
        return energies(sim, state)[self.name]
