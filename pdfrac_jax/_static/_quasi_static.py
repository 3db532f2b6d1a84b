"""Quasi-static loading: equilibria at a sequence of load times, bonds broken between them.

At each load time the equilibrium is solved with the bond state frozen, then the law
updates the bonds from the equilibrium's strains; while any bond broke, the same load
time is solved again with the new bond set. Where Newton fails (bonds soften, or a crack
runs at fixed load), adaptive dynamic relaxation with breaking takes over (`_relaxation`)
and Newton finishes from its state. A load time is marked unstable where its breaking
did not settle within `max_rounds` solves, or where bonds broke and either the largest
reaction fell by more than half or the relaxation was needed: the crack grew between two
load steps as a dynamic event, and the curve between them is not resolved (finer load
steps, or a dynamic run, show it).
"""

import dataclasses
import time as _time

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._conditions import reactions
from .._errors import SceneError
from .._stepper import bond_update
from ._equilibrium import _RTOL, check_static, equilibrium
from ._relaxation import relax


@dataclasses.dataclass(frozen=True)
class QuasiStatic:
    """The load-displacement record of `quasi_static`, per load time (NumPy arrays).

    times [n] (s, the conditions' and loads' time); reactions [n, n_motions, d]: the
    force each displacement condition exerts on the body (N/m in 2D); displacements
    [n, n_motions, d]: the mean displacement of its held nodes (m); newton_steps [n]
    (all rounds together); rounds [n]: equilibria solved (1 + rounds that broke bonds);
    broken [n]: bonds broken at that load time; unstable [n]; converged [n] (the last
    equilibrium's Newton); relaxation_iterations [n] (where Newton failed); fields:
    u [n, d, *grid] (m) when asked for; names: the conditions' names; state: the last
    equilibrium; wall_time (s).
    """

    times: np.ndarray
    reactions: np.ndarray
    displacements: np.ndarray
    newton_steps: np.ndarray
    rounds: np.ndarray
    broken: np.ndarray
    unstable: np.ndarray
    converged: np.ndarray
    relaxation_iterations: np.ndarray
    names: tuple[str, ...]
    state: object
    fields: dict = dataclasses.field(default_factory=dict)
    wall_time: float = 0.0


def _check_law(sim) -> None:
    law = sim.model.degradation
    if getattr(law, "failure_integral", None) is not None:
        raise SceneError(
            f"quasi_static: the {type(law).__name__} law integrates over time, which load "
            "steps do not have; use degradation = 'instant_break', 'max_strain' or 'elastic'."
        )


@eqx.filter_jit
def _solve_and_break(sim, state, t, relax_first, max_iterations):
    """One round: (dynamic relaxation with breaking first, where Newton failed from this
    state) the equilibrium, then the law's update of the bonds from its strains."""
    relaxed, before = 0, state.intact
    if relax_first:
        rtol = _RTOL[jnp.dtype(state.u.dtype)]
        state, relaxed, _, _ = relax(sim, state, t, rtol, max_iterations)
    eq = equilibrium(sim, state, t)
    s = eq.state
    intact, history, _, _ = bond_update(sim, s.u, s.intact, s.history)
    broken = jnp.sum(before & ~intact)
    s = eqx.tree_at(
        lambda x: (x.intact, x.history), s, (intact, history), is_leaf=lambda x: x is None
    )
    return eq, s, broken, reactions(sim, eq.state)["displacement"], relaxed


def quasi_static(
    setup, times, *, max_rounds: int = 50, max_relaxation: int = 200_000, save_u: bool = False
) -> QuasiStatic:
    """The Setup's displacement conditions and loads brought in quasi-statically.

    Arguments:
        setup: a Setup whose conditions are displacements (values at time t: U(t), the
            time functions as in a dynamic run) and whose law does not depend on time
            (instant, max-strain, or none).
        times: the load times (s), increasing; each is an equilibrium.
        max_rounds: equilibria per load time while bonds keep breaking.
        max_relaxation: iterations of the dynamic relaxation where Newton fails.
        save_u: keep u at every load time in `fields["u"]`.
    """
    sim = setup.simulation
    check_static(sim)
    _check_law(sim)
    times = np.asarray(times, float)
    if times.ndim != 1 or times.size < 1 or np.any(np.diff(times) <= 0):
        raise SceneError("quasi_static: give the load times as an increasing 1-D sequence (s).")
    t0 = _time.perf_counter()
    state, rows, fields = setup.state, [], []
    last = None
    for t in times:
        steps, relaxations, broken_here, converged = 0, 0, 0, True
        t_array = jnp.asarray(t, state.u.dtype)
        rounds = 0
        while rounds < max_rounds:
            rounds += 1
            eq, new, broken, mean, _ = _solve_and_break(sim, state, t_array, False, 0)
            if not bool(eq.converged):  # softening or a running crack: relax, then Newton
                eq, new, broken, mean, n = _solve_and_break(
                    sim, state, t_array, True, max_relaxation
                )
                relaxations += int(n)
            state = new
            steps += int(eq.newton_steps)
            converged = bool(eq.converged)
            broken_here += int(broken)
            if int(broken) == 0:
                break
        reactions_k = np.asarray(eq.reactions)
        largest = float(np.max(np.abs(reactions_k), initial=0.0))
        fell = last is not None and largest < 0.5 * last
        unstable = (int(broken) > 0) or (broken_here > 0 and (fell or relaxations > 0))
        rows.append(
            (
                reactions_k,
                np.asarray(mean),
                steps,
                rounds,
                broken_here,
                unstable,
                converged,
                relaxations,
            )
        )
        last = largest
        if save_u:
            fields.append(np.asarray(eq.state.u))
    columns = list(zip(*rows, strict=True))
    return QuasiStatic(
        times=times,
        reactions=np.stack(columns[0]),
        displacements=np.stack(columns[1]),
        newton_steps=np.asarray(columns[2]),
        rounds=np.asarray(columns[3]),
        broken=np.asarray(columns[4]),
        unstable=np.asarray(columns[5]),
        converged=np.asarray(columns[6]),
        relaxation_iterations=np.asarray(columns[7]),
        names=tuple(m.name for m in sim.motions),
        state=state,
        fields={"u": np.stack(fields)} if save_u else {},
        wall_time=_time.perf_counter() - t0,
    )
