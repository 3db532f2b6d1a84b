"""The registry of what a run can save: node fields and energies, with their units.

One table serves the frame computation (`compute_frame`), the run-file writer and
reader, and the figures. Adding an output field is one `OutputField` row here.
"""

from collections.abc import Callable
from typing import NamedTuple

from ._model import node_damage, strain_concentration, strain_energy_density


class OutputField(NamedTuple):
    """A savable node field.

    name: its key in frames, SaveAt and the run file (/fields/<name>);
    units: SI units (the HDF5 `units` attribute); vector: one value per component
    (stored with the components last) or a scalar; compress: gzip in the run file
    (worth it for mostly-zero fields); compute(sim, state): the field [(d,) *grid].
    """

    name: str
    units: str
    vector: bool
    compress: bool
    description: str
    compute: Callable


FIELDS: dict[str, OutputField] = {
    f.name: f
    for f in (
        OutputField(
            "u", "m", True, False, "displacement", lambda sim, s: sim.absolute(s.u, s.time)
        ),
        OutputField(
            "v",
            "m/s",
            True,
            False,
            "velocity",
            lambda sim, s: sim.absolute(s.v, s.time, velocity=True),
        ),
        OutputField(
            "damage",
            "1",
            False,
            # Mostly exact zeros: compresses many times. The float fields hardly compress,
            # and gzip would cost ~10 ms each per frame on the paper's grid.
            True,
            "node damage (share of bond weight lost)",
            lambda sim, s: node_damage(sim.model, sim.lattice, s.intact, s.history),
        ),
        OutputField(
            "W",
            "J/m^3",
            False,
            False,
            "strain-energy density",
            lambda sim, s: strain_energy_density(sim.model, sim.lattice, s.u, s.intact, s.history),
        ),
        OutputField(
            "Z",
            "1",
            False,
            False,
            "strain concentration (max r / r_c over intact bonds)",
            lambda sim, s: strain_concentration(sim.model, sim.lattice, s.u, s.intact),
        ),
    )
}

ENERGY_UNITS = "J/m"  # 2D: per unit thickness


def energy_units(dim: int) -> str:
    """Units of an energy of a dim-D run: per unit thickness in 2D."""
    return ENERGY_UNITS if dim == 2 else "J"


def force_units(dim: int) -> str:
    """Units of a total force (a reaction) of a dim-D run: per unit thickness in 2D."""
    return "N/m" if dim == 2 else "N"


def reaction_units(key: str, dim: int) -> str:
    """Units of a reaction series ("force" or "displacement") of a dim-D run."""
    return force_units(dim) if key == "force" else "m"


ENERGY_NAMES = (
    "kinetic",
    "elastic",
    "damage",
    "external_work",
    "residual",
    "failure",
    "process_zone",
)
