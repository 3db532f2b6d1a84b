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

from ._degradation import TimeIntegratedDegradation
from ._errors import SceneError
from ._lattice import Lattice
from ._loads import BodyForce, Constant, Ramp, Step, UserTimeFunction
from ._potential import ConvexConcavePotential, ExponentialPotential
from ._solver import Simulation
from ._state import State


class Scales(eqx.Module):
    """Units of the nondimensional form: length (m), time (s), bond energy (J/m^2)."""

    length: float
    time: float
    energy: float

    def __check_init__(self):
        for name in ("length", "time", "energy"):
            if not getattr(self, name) > 0:
                raise SceneError(f"Scales.{name} = {getattr(self, name)!r} must be positive.")


def _scale_potential(pot, s: Scales, forward: bool):
    L, G = (s.length, s.energy) if forward else (1 / s.length, 1 / s.energy)
    if isinstance(pot, ExponentialPotential):
        return ExponentialPotential(pot.C / G, pot.beta * L)
    if isinstance(pot, ConvexConcavePotential):
        return ConvexConcavePotential(
            pot.stiffness * L / G, pot.C_tension / G, pot.C_compression / G
        )
    raise SceneError(f"no nondimensional rule for {type(pot).__name__}; add one in _nondim.py.")


def _scale_time_function(tf, T0: float):
    if isinstance(tf, Constant):
        return tf
    if isinstance(tf, Ramp):
        return Ramp(tf.duration / T0)
    if isinstance(tf, Step):
        return Step(tf.start / T0, tf.stop / T0)
    if isinstance(tf, UserTimeFunction):
        f = tf.function
        return UserTimeFunction(lambda t: f(T0 * t))
    raise SceneError(f"no nondimensional rule for {type(tf).__name__}.")


def _convert(sim: Simulation, s: Scales, forward: bool) -> Simulation:
    L, T0, G = (s.length, s.time, s.energy) if forward else (1 / s.length, 1 / s.time, 1 / s.energy)
    model = sim.model
    law = model.degradation
    if isinstance(law, TimeIntegratedDegradation):
        law = TimeIntegratedDegradation(law.failure_integral / (L**0.5 * T0), law.onset_ratio)
    model = eqx.tree_at(
        lambda m: (m.potential, m.density, m.degradation),
        model,
        (_scale_potential(model.potential, s, forward), model.density * L**3 / (G * T0**2), law),
    )
    lat = sim.lattice
    lattice = Lattice(
        shape=lat.shape,
        offsets=lat.offsets,
        halo=lat.halo,
        origin=tuple(o / L for o in lat.origin),
        spacing=lat.spacing / L,
        horizon=lat.horizon / L,
        material=lat.material,
        intact0=lat.intact0,
    )
    loads = tuple(
        BodyForce(load.field * L**2 / G, _scale_time_function(load.time_function, T0))
        for load in sim.loads
    )
    return Simulation(model, lattice, loads, sim.dt / T0, sim.track_energy)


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
    if history is not None:  # max r (m^(1/2)) or its time integral (m^(1/2) s)
        per = L**0.5 * (T0 if isinstance(sim.model.degradation, TimeIntegratedDegradation) else 1)
        history = history / per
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
        ),
        is_leaf=lambda x: x is None,
    )
