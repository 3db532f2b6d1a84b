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

Energies: E at each equilibrium; D, the energy the law released; W, the external work,
the trapezoid of the external force density (the grips' reactions and the loads: at
equilibrium minus the internal force) over the change of u between equilibria in turn.
For a linear response the trapezoid is exact, so E + D - W (the residual) is the
solver's error; a crack that runs between two load steps loses what a dynamic event
would radiate, and the residual then measures it.
"""

import contextlib
import dataclasses
import sys
import time as _time
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._driver import compute_frame
from .._driver._signals import stop_on_signals
from .._errors import SceneError
from .._fields import ENERGY_NAMES
from .._loads import body_force
from .._stepper import bond_update
from ._equilibrium import _RTOL, check_static, equilibrium
from ._qs_file import COLUMNS, QuasiStaticFile, interruption
from ._relaxation import relax


@dataclasses.dataclass(frozen=True)
class QuasiStatic:
    """The load-displacement record of `quasi_static`, per load time (NumPy arrays).

    times [n] (s, the conditions' and loads' time); reactions [n, n_motions, d]: the
    force each displacement condition exerts on the body (N/m in 2D); displacements
    [n, n_motions, d]: the mean displacement of its held nodes (m); newton_steps [n]
    (all rounds together); rounds [n]: equilibria solved (1 + rounds that broke bonds);
    broken [n]: bonds broken at that load time; unstable [n]; converged [n] (the last
    equilibrium's Newton); relaxation_iterations [n] (where Newton failed); energies
    {kinetic (0), elastic, damage, external_work, residual: [n]} (J/m in 2D); fields:
    u [n, d, *grid] (m) when asked for; names: the conditions' names; state: the last
    equilibrium; wall_time (s, this call's).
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
    energies: dict = dataclasses.field(default_factory=dict)
    fields: dict = dataclasses.field(default_factory=dict)
    wall_time: float = 0.0


def _check_law(sim) -> None:
    law = sim.model.degradation
    if getattr(law, "failure_integral", None) is not None:
        raise SceneError(
            f"quasi_static: the {type(law).__name__} law integrates over time, which load "
            "steps do not have; use degradation = 'instant_break', 'max_strain' or 'elastic'."
        )


def _external(sim, state, t):
    """The external force density at an equilibrium: the loads on the free dofs, the
    grips' reactions plus the loads on the held ones; minus the internal force."""
    rho = sim.model.density
    return jnp.where(sim.lattice.material, body_force(sim.loads, t, state.u) - rho * state.a, 0.0)


@eqx.filter_jit
def _solve_and_break(sim, state, external, t, relax_first, max_iterations):
    """One round from `state` (an equilibrium whose external force density is
    `external`): (dynamic relaxation with breaking first, where Newton failed from this
    state) the equilibrium, then the law's update of the bonds from its strains, with
    the work done between the two equilibria and the energy released added to the
    state's sums."""
    relaxed, before = 0, state.intact
    start, released = state, jnp.zeros((), state.u.dtype)
    if relax_first:
        rtol = _RTOL[jnp.dtype(state.u.dtype)]
        state, relaxed, _, _, released = relax(sim, state, t, rtol, max_iterations)
    eq = equilibrium(sim, state, t)
    s = eq.state
    external_new = _external(sim, s, t)
    volume = sim.lattice.node_volume()
    work = 0.5 * volume * jnp.sum((external + external_new) * (s.u - start.u))
    intact, history, _, more = bond_update(sim, s.u, s.intact, s.history)
    if more is not None:
        released = released + jnp.sum(more)
    broken = jnp.sum(before & ~intact)
    s = eqx.tree_at(
        lambda x: (x.intact, x.history, x.external_work, x.damage_energy),
        s,
        (intact, history, s.external_work + work, s.damage_energy + released),
        is_leaf=lambda x: x is None,
    )
    return eq, s, external_new, broken, relaxed


def quasi_static(
    setup,
    times=None,
    *,
    output: str | None = None,
    overwrite: bool = False,
    resume: bool = False,
    progress: bool | Callable = False,
    max_rounds: int | None = None,
    max_relaxation: int = 200_000,
    save_u: bool = False,
) -> QuasiStatic:
    """The Setup's displacement conditions and loads brought in quasi-statically.

    Arguments:
        setup: a Setup whose conditions are displacements (values at time t: U(t), the
            time functions as in a dynamic run) and whose law does not depend on time
            (instant, max-strain, or none); a quasi-static scene's (`time.scheme`).
        times: the load times (s), increasing; each is an equilibrium (default: the
            scene's, t = 0 and its load_steps or load_times).
        output: an HDF5 run file to write each load time to as it is solved: its
            fields (the scene's output.fields), energies and reactions as frames at
            the load times, the solver's record in /quasi_static, a restart point.
        overwrite: replace an existing `output` (never any other file).
        resume: continue the interrupted run in `output` from its last load time.
        progress: a line per load time on stderr (or a callable(done, n_times, t)).
        max_rounds: equilibria per load time while bonds keep breaking (default the
            scene's time.max_rounds, else 50).
        max_relaxation: iterations of the dynamic relaxation where Newton fails.
        save_u: keep u at every load time in `fields["u"]`.
    """
    sim = setup.simulation
    check_static(sim)
    _check_law(sim)
    times = setup.load_times if times is None else times
    if times is None:
        raise SceneError(
            "quasi_static: give the load times (s), or a quasi-static scene's Setup "
            "(time.scheme = 'quasi_static')."
        )
    times = np.asarray(times, float)
    if times.ndim != 1 or times.size < 1 or np.any(np.diff(times) <= 0):
        raise SceneError("quasi_static: give the load times as an increasing 1-D sequence (s).")
    if resume and output is None:
        raise ValueError("quasi_static(resume=True) needs the run file to continue: output=PATH.")
    if max_rounds is None:
        scene = setup.scene
        max_rounds = 50 if scene is None else scene.time.max_rounds
    t0 = _time.perf_counter()
    state, rows, fields, first = setup.state, [], [], 0
    last = None
    file = None
    if output is not None:
        if resume:
            file, state, first, last = QuasiStaticFile.reopen(output, setup, times)
        else:
            file = QuasiStaticFile.create(output, setup, len(times), overwrite=overwrite)
    state = eqx.tree_at(lambda s: s.step, state, jnp.asarray(first, state.step.dtype))
    external = _external(sim, state, jnp.asarray(state.time, state.u.dtype))
    no_motions = np.zeros((0, sim.lattice.dim))
    with file.writer if file else contextlib.nullcontext(), stop_on_signals() as stop:
        for k in range(first, len(times)):
            t = times[k]
            steps, relaxations, broken_here, converged = 0, 0, 0, True
            t_array = jnp.asarray(t, state.u.dtype)
            rounds = 0
            while rounds < max_rounds:
                rounds += 1
                out = _solve_and_break(sim, state, external, t_array, False, 0)
                if not bool(out[0].converged):  # softening or a running crack: relax
                    out = _solve_and_break(sim, state, external, t_array, True, max_relaxation)
                    relaxations += int(out[4])
                eq, state, external, broken, _ = out
                steps += int(eq.newton_steps)
                converged = bool(eq.converged)
                broken_here += int(broken)
                if int(broken) == 0:
                    break
            state = eqx.tree_at(lambda s: s.step, state, jnp.asarray(k + 1, state.step.dtype))
            reactions_k = np.asarray(eq.reactions)
            largest = float(np.max(np.abs(reactions_k), initial=0.0))
            fell = last is not None and largest < 0.5 * last
            unstable = (int(broken) > 0) or (broken_here > 0 and (fell or relaxations > 0))
            row = dict(
                newton_steps=steps,
                rounds=rounds,
                broken=broken_here,
                unstable=unstable,
                converged=converged,
                relaxation_iterations=relaxations,
            )
            # One frame serves the record (energies, the grips' mean displacements) and
            # the run file (with its fields).
            saved = file.fields if file is not None else ()
            frame = jax.device_get(compute_frame(sim, state, saved, energies=True))
            mean = frame["reactions"]["displacement"] if "reactions" in frame else no_motions
            energy = {key: float(frame["energies"][key]) for key in ENERGY_NAMES[:5]}
            rows.append((reactions_k, np.asarray(mean), row, energy))
            last = largest
            if save_u:
                fields.append(np.asarray(state.u))
            if file is not None:
                file.write(float(t), frame, reactions_k, row, state)
            if callable(progress):
                progress(k + 1, len(times), float(t))
            elif progress:
                print(_progress_line(k, times, reactions_k, row, t0), file=sys.stderr, flush=True)
            if stop and k + 1 < len(times):
                path = file.writer.path if file else None
                raise interruption(stop, k + 1, len(times), float(t), path)
        if file is not None:
            wall = _time.perf_counter() - t0
            file.writer.close(completed=True, attrs=dict(wall_time_s=wall))
    return _record(sim, times[first:], rows, state, fields, save_u, _time.perf_counter() - t0)


def _progress_line(k, times, reactions_k, row, t0) -> str:
    flag = " unstable" if row["unstable"] else ""
    return (
        f"load time {k + 1}/{len(times)}: t = {times[k]:.4g} s, largest reaction "
        f"{np.max(np.abs(reactions_k), initial=0.0):.4g} N/m, {row['newton_steps']} Newton "
        f"step(s), {row['broken']} bond(s) broken{flag}; {_time.perf_counter() - t0:.0f} s"
    )


def _record(sim, times, rows, state, fields, save_u, wall_time) -> QuasiStatic:
    n_motions, dim = len(sim.motions), sim.lattice.dim
    if not rows:
        empty = np.zeros((0, n_motions, dim))
        columns = {name: np.zeros(0, dtype) for name, dtype in COLUMNS.items()}
        return QuasiStatic(
            times=times, reactions=empty, displacements=empty, **columns,
            names=tuple(m.name for m in sim.motions), state=state, wall_time=wall_time,
        )  # fmt: skip
    forces, means, records, energy = zip(*rows, strict=True)
    return QuasiStatic(
        times=times,
        reactions=np.stack(forces),
        displacements=np.stack(means),
        **{name: np.asarray([r[name] for r in records], dtype) for name, dtype in COLUMNS.items()},
        names=tuple(m.name for m in sim.motions),
        state=state,
        energies={key: np.asarray([e[key] for e in energy]) for key in ENERGY_NAMES[:5]},
        fields={"u": np.stack(fields)} if save_u else {},
        wall_time=wall_time,
    )
