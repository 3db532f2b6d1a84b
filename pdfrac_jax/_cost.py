"""What a scene's run is made of, and what each piece costs (`pdfrac info`).

The step program holds the elastic force and the Verlet update, the degradation law's
update (with its per-bond history if the law keeps one) and the per-node energy
accumulators (kept: without them the step measured slower, and the energy check needs
them; `Simulation(track_energy=False)` drops them in Python); nothing else. Frames compute only the
fields saved at that step; the energy check runs every `check_every` steps when no
frame with energies falls in between. Costs are measured on the scene's own grid.
"""

import dataclasses
import time

import equinox as eqx
import jax
import numpy as np

from ._degradation import NoDegradation
from ._driver import Setup
from ._driver._checks import energy_check
from ._driver._frames import _frame_program
from ._initial import initial_state
from ._stepper import Simulation, advance


def _ms_per_step(variants: list, steps: int, repeats: int) -> list[float]:
    """Median ms per step of each (sim, state), timed in alternation (the machine's
    noise then moves all of them alike)."""
    states = [jax.block_until_ready(advance(sim, st, steps)) for sim, st in variants]  # compile
    times = [[] for _ in variants]
    for _ in range(repeats):
        for i, (sim, _) in enumerate(variants):
            t0 = time.perf_counter()
            states[i] = jax.block_until_ready(advance(sim, states[i], steps))
            times[i].append((time.perf_counter() - t0) / steps)
    return [1e3 * float(np.median(t)) for t in times]


def _ms_per_call(program, repeats: int) -> float:
    jax.block_until_ready(program())  # compiles
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(program())
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def _variant(sim: Simulation, *, degradation=None, track_energy: bool) -> Simulation:
    model = sim.model
    if degradation is not None:
        model = eqx.tree_at(lambda m: m.degradation, model, degradation)
    return dataclasses.replace(sim, model=model, track_energy=track_energy)


def run_pieces(setup: Setup, *, steps: int = 20, repeats: int = 7) -> list[dict]:
    """The pieces of a Setup's run, each with its measured cost.

    Returns:
        Rows {piece, what, ms (per step or per call), calls (per run), run_s (ms x
        calls / 1000)}: the step's parts as increments (force + Verlet, the law, the
        energy accumulators: what the scene's step program contains; the variants
        timed in alternation, `repeats` rounds of `steps` steps), then the
        programs that run at save steps (one per saved field, the energies) and the
        energy check.
    """
    sim, n = setup.simulation, setup.n_steps
    law = sim.model.degradation
    rows = []
    elastic = _variant(sim, degradation=NoDegradation(), track_energy=False)
    variants = [(elastic, initial_state(elastic)), (_variant(sim, track_energy=False), setup.state)]
    if sim.track_energy:
        variants.append((sim, setup.state))
    contact = sim.model.contact is not None
    conditions = bool(sim.motions or sim.impactors) or sim.no_fail is not None or contact
    if conditions:  # the same step without the conditions, timed in the same alternation
        model = dataclasses.replace(sim.model, contact=None)
        bare = dataclasses.replace(sim, motions=(), no_fail=None, model=model, impactors=())
        variants.append((bare, setup.state))
    ms = _ms_per_step(variants, steps, repeats)
    rows.append(
        dict(piece="force + Verlet", what="elastic bond forces, velocity Verlet", ms=ms[0], calls=n)
    )
    history = "per-bond history" if setup.state.history is not None else "no history"
    rows.append(
        dict(
            piece=f"law {type(law).__name__}",
            what=f"bond updates, {history}",
            ms=ms[1] - ms[0],
            calls=n,
        )
    )
    if sim.track_energy:
        rows.append(
            dict(
                piece="energy accumulators",
                what="external work, released energy",
                ms=ms[2] - ms[1],
                calls=n,
            )
        )
    else:
        rows.append(
            dict(
                piece="energy accumulators",
                what="not compiled (no energies saved)",
                ms=0.0,
                calls=0,
            )
        )
    if conditions:
        parts = [f"{len(sim.motions)} prescribed motion(s)"] if sim.motions else []
        parts += ["no-fail bonds"] if sim.no_fail is not None else []
        parts += ["contact"] if contact else []
        parts += [f"{len(sim.impactors)} impactor(s)"] if sim.impactors else []
        rows.append(
            dict(
                piece="conditions",
                what=", ".join(parts) + " (the step with them minus without)",
                ms=ms[-2 if sim.track_energy else 1] - ms[-1],
                calls=n,
            )
        )
    saveat = setup.saveat
    steps_saved = [s for s in saveat.all_steps if s <= n]
    for name in saveat.all_fields:
        count = sum(name in saveat.fields_at(s) for s in steps_saved)
        ms = _ms_per_call(lambda f=(name,): _frame_program(sim, setup.state, f, False), repeats)
        rows.append(
            dict(piece=f"frame: {name}", what="computed only when saved", ms=ms, calls=count)
        )
    if saveat.energies:
        ms = _ms_per_call(lambda: _frame_program(sim, setup.state, (), True), repeats)
        rows.append(
            dict(
                piece="frame: energies", what="K, E, D, W_ext, F, P", ms=ms, calls=len(steps_saved)
            )
        )
    if sim.track_energy and setup.energy_tolerance > 0:
        ms = _ms_per_call(lambda: energy_check(sim, setup.state), repeats)
        checks = (
            max(0, n // setup.check_every - len(steps_saved))
            if saveat.energies
            else (n // setup.check_every)
        )
        rows.append(
            dict(
                piece="energy check",
                what=f"every {setup.check_every} steps between frames with energies",
                ms=ms,
                calls=checks,
            )
        )
    for r in rows:
        r["run_s"] = r["ms"] * r["calls"] / 1e3
    return rows
