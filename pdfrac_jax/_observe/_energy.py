"""Energies as observables."""

import equinox as eqx

from .._energies import ENERGY_NAMES, energies
from ._base import AbstractObservable


class Energy(AbstractObservable):
    """One energy of the state (J/m in 2D): "kinetic", "elastic", "damage",
    "external_work" or "residual" (see `pdfrac_jax.energies`)."""

    name: str = eqx.field(static=True)

    def __check_init__(self):
        if self.name not in ENERGY_NAMES:
            raise ValueError(f"Energy(name={self.name!r}): choose one of {ENERGY_NAMES}.")

    def __call__(self, sim, state):
        return energies(sim, state, names=(self.name,))[self.name]
