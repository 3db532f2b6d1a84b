"""A run, ready to go: the simulation, its initial state and what to save, in one object."""

from typing import Any

import equinox as eqx
import numpy as np
from jaxtyping import Array, Float

from .._contact import stability_limit
from .._initial import initial_state
from .._stability import stable_time_step
from .._state import State
from .._stepper import Simulation
from ._saveat import SaveAt


class Setup(eqx.Module):
    """Everything `solve` needs. Built by `Scene.build()` or `Setup.from_simulation`.

    simulation: model, lattice, loads and the time step; state: the state at the first
    step; saveat: what is saved and when; points: node coordinates [*grid, d] (m);
    n_steps: steps to run; dt: the time step (s); dt_limit: the exact stability limit
    of velocity Verlet on this lattice (s); energy_tolerance and check_every: the energy
    balance check of `solve`; scene: the Scene it was built from (None for a Setup made
    in Python; a run file then stores no scene text); load_times: a quasi-static
    Setup's equilibria (s; `quasi_static` solves them, `solve` refuses it), else None.
    Arrays (parameters, loads, initial fields) are pytree leaves: a Setup can be
    modified with `eqx.tree_at`, vmapped over and differentiated through.
    """

    simulation: Simulation
    state: State
    saveat: SaveAt
    points: Float[Array, "*grid dim"]
    n_steps: int = eqx.field(static=True)
    dt: float = eqx.field(static=True)
    dt_limit: float = eqx.field(static=True)
    energy_tolerance: float = eqx.field(static=True, default=0.05, kw_only=True)
    check_every: int = eqx.field(static=True, default=100, kw_only=True)
    load_times: tuple[float, ...] | None = eqx.field(static=True, default=None, kw_only=True)
    scene: Any = eqx.field(static=True, default=None, kw_only=True)

    def __check_init__(self):
        if isinstance(self.n_steps, bool) or not isinstance(self.n_steps, int | np.integer):
            raise TypeError(f"Setup.n_steps = {self.n_steps!r} must be an integer.")
        if self.n_steps < 0:
            raise ValueError(f"Setup.n_steps = {self.n_steps} must be >= 0.")
        if not self.energy_tolerance >= 0:
            raise ValueError(
                f"Setup.energy_tolerance = {self.energy_tolerance!r} must be >= 0 (0 disables)."
            )
        if isinstance(self.check_every, bool) or not self.check_every >= 1:
            raise ValueError(f"Setup.check_every = {self.check_every!r} must be >= 1 (steps).")

    @classmethod
    def from_simulation(
        cls,
        simulation: Simulation,
        n_steps: int,
        *,
        saveat: SaveAt | None = None,
        state: State | None = None,
        dt_limit: float | None = None,
        energy_tolerance: float = 0.05,
        check_every: int = 100,
    ) -> "Setup":
        """A Setup for a Simulation built in Python.

        Arguments:
            simulation: the Simulation.
            n_steps: number of steps to run.
            saveat: what to save (default: u and damage at the first and last step).
            state: the initial state (default `initial_state(simulation)`: at rest).
            dt_limit: the stability limit (s), computed when not given.
            energy_tolerance, check_every: see `solve`.

        Returns:
            The Setup.
        """
        lattice = simulation.lattice
        if dt_limit is None:  # the lattice's, with any impactor's penalty spring
            dt_limit = float(stable_time_step(simulation.model, lattice))
            density = simulation.model.density
            dt_limit = stability_limit(dt_limit, simulation.impactors, density)
        return cls(
            simulation=simulation,
            state=initial_state(simulation) if state is None else state,
            saveat=SaveAt(steps=(0, n_steps)) if saveat is None else saveat,
            points=lattice.node_points(),
            n_steps=n_steps,
            dt=float(simulation.dt),
            dt_limit=float(dt_limit),
            energy_tolerance=energy_tolerance,
            check_every=check_every,
        )

    def parameters(self) -> dict[str, tuple[float, str]]:
        """The run's scalar parameters with their SI units (what the run file stores)."""
        sim = self.simulation
        pot = sim.model.potential
        return {
            "dt": (self.dt, "s"),
            "dt_limit": (self.dt_limit, "s"),
            "C_plus": (float(pot.C_plus), "J/m^2"),
            "bond_stiffness": (float(pot.curvature_at_zero()), "J/m^3"),
            "critical_r": (float(pot.critical_r), "m^(1/2)"),
            "density": (float(sim.model.density), "kg/m^3"),
            "spacing": (float(sim.lattice.spacing), "m"),
            "horizon": (float(sim.lattice.horizon), "m"),
        }
