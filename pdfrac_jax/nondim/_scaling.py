"""Nondimensional form of a simulation (seed section 8) and back.

With a length L (m), a time T0 (s) and a bond-energy unit G (J/m^2, the units of g):
  x = L x^, t = T0 t^, u = L u^, r = sqrt(L) r^, g(r) = G g^(r^),
  rho^ = rho L^3 / (G T0^2),  b^ = b L^2 / G,  beta^ = beta L,  g''(0)^ = g''(0) L / G,
  energies E^ = E / (G L) (2D, per unit thickness), x^D^ = x^D / (sqrt(L) T0).
The equation of motion keeps its form, rho^ u^'' = f^[u^] + b^, so the same solver runs
either version. The seed's section 8 writes rho = rho_bar L^2 / (g_inf T0^2); its kernel
keeps a nondimensional eps in the denominator and its g carries the energy unit g_inf, so
its groups differ from these by powers of L; the structure (one density group, one load
group, r scaled by sqrt(L)) is the same.
"""

import equinox as eqx

from .._errors import SceneError
from .._state import State
from .._stepper import Simulation


class Scales(eqx.Module):
    """Units of the nondimensional form: length (m), time (s), bond energy (J/m^2)."""

    length: float
    time: float
    energy: float

    def __check_init__(self):
        for name in ("length", "time", "energy"):
            if not getattr(self, name) > 0:
                raise SceneError(f"Scales.{name} = {getattr(self, name)!r} must be positive.")


def _convert(sim: Simulation, s: Scales, forward: bool) -> Simulation:
    """Each component rescales itself (`scaled` on the potential, the law, the lattice,
    the loads, the prescribed motions and the contact); the density is the one group kept here."""
    L, T0, G = (s.length, s.time, s.energy) if forward else (1 / s.length, 1 / s.time, 1 / s.energy)
    model = sim.model
    model = eqx.tree_at(
        lambda m: (m.potential, m.density, m.degradation),
        model,
        (
            model.potential.scaled(L, G),
            model.density * L**3 / (G * T0**2),
            model.degradation.scaled(L, T0),
        ),
    )
    if model.contact is not None:
        model = eqx.tree_at(lambda m: m.contact, model, model.contact.scaled(L))
    loads = tuple(load.scaled(L, T0, G) for load in sim.loads)
    lattice = sim.lattice.scaled(L)
    V = sim.frame_velocity
    return Simulation(
        model,
        lattice,
        loads,
        sim.dt / T0,
        track_energy=sim.track_energy,
        frame_velocity=None if V is None else V * T0 / L,
        motions=tuple(m.scaled(L, T0) for m in sim.motions),
        no_fail=sim.no_fail,
        impactors=tuple(d.scaled(L, T0, G) for d in sim.impactors),
    )


def to_nondimensional(sim: Simulation, scales: Scales) -> Simulation:
    """The same simulation in nondimensional variables."""
    return _convert(sim, scales, True)


def to_dimensional(sim: Simulation, scales: Scales) -> Simulation:
    """Back to SI from `to_nondimensional`'s result."""
    return _convert(sim, scales, False)


def state_to_nondimensional(state: State, scales: Scales, sim: Simulation) -> State:
    """A state of the SI simulation `sim` in nondimensional variables."""
    return _scale_state(state, sim, scales.length, scales.time, scales.energy)


def state_to_dimensional(state: State, scales: Scales, sim: Simulation) -> State:
    """Back to SI; `sim` is the SI simulation (its degradation law fixes the history's units)."""
    return _scale_state(state, sim, 1 / scales.length, 1 / scales.time, 1 / scales.energy)


def _scale_state(state: State, sim: Simulation, L, T0, G) -> State:
    energy = 1.0 / (G * L)  # 2D: energies per unit thickness scale with G L
    history = state.history
    if history is not None:  # in the law's own units (max r: m^(1/2); its integral: m^(1/2) s)
        history = history / sim.model.degradation.history_unit(L, T0)
    return eqx.tree_at(
        lambda st: (
            st.u,
            st.v,
            st.a,
            st.time,
            st.external_work,
            st.damage_energy,
            st.pending_external_work,
            st.pending_damage_energy,
            st.reference_energy,
            st.history,
            st.impactor_displacement,
            st.impactor_velocity,
            st.impactor_force,
        ),
        state,
        (
            state.u / L,
            state.v * T0 / L,
            state.a * T0**2 / L,
            state.time / T0,
            state.external_work * energy,
            state.damage_energy * energy,
            state.pending_external_work * energy,
            state.pending_damage_energy * energy,
            state.reference_energy * energy,
            history,
            *_scale_impactors(state, L, T0, G),
        ),
        is_leaf=lambda x: x is None,
    )


def _scale_impactors(state: State, L, T0, G):
    """The impactors' displacement, velocity and force on the body (N/m: as G)."""
    if state.impactor_displacement is None:
        return None, None, None
    return (
        state.impactor_displacement / L,
        state.impactor_velocity * T0 / L,
        state.impactor_force / G,
    )
