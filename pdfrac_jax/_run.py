"""Host-side driver: chunks of jit-compiled steps between save points, saves, run-time checks."""

import sys
import time as _time
from collections.abc import Callable

import equinox as eqx
import jax
import numpy as np

from ._errors import SimulationError
from ._model import (
    failure_and_process_zone,
    node_damage,
    strain_concentration,
    strain_energy_density,
)
from ._solver import Simulation, advance, energies, first_nonfinite_step
from ._state import State

FIELD_UNITS = {"u": "m", "v": "m/s", "damage": "1", "W": "J/m^3", "Z": "1"}
ENERGY_NAMES = (
    "kinetic",
    "elastic",
    "damage",
    "external_work",
    "residual",
    "failure",
    "process_zone",
)


class SaveAt(eqx.Module):
    """Which steps are saved and what is computed there (nothing else is).

    steps: step indices (sorted, unique) at which `fields` (any of "u", "v", "damage",
    "W", "Z") are saved; extra: further (steps, fields) schedules, for example damage
    alone every few steps. Energies (kinetic, elastic, damage, external work, residual,
    failure, process zone) are saved at every step of any schedule when `energies`.
    """

    steps: tuple[int, ...] = eqx.field(static=True)
    fields: tuple[str, ...] = eqx.field(static=True, default=("u", "damage"))
    energies: bool = eqx.field(static=True, default=True)
    extra: tuple[tuple[tuple[int, ...], tuple[str, ...]], ...] = eqx.field(static=True, default=())

    def __check_init__(self):
        for steps, fields in ((self.steps, self.fields),) + self.extra:
            unknown = [f for f in fields if f not in FIELD_UNITS]
            if unknown:
                raise ValueError(
                    f"SaveAt.fields: unknown {unknown}; choose from {tuple(FIELD_UNITS)}."
                )
            if list(steps) != sorted(set(steps)) or (steps and steps[0] < 0):
                raise ValueError("SaveAt.steps must be sorted, unique, non-negative step indices.")

    @property
    def all_steps(self) -> tuple[int, ...]:
        return tuple(sorted(set(self.steps).union(*(set(s) for s, _ in self.extra))))

    @property
    def all_fields(self) -> tuple[str, ...]:
        names = set(self.fields).union(*(set(f) for _, f in self.extra))
        return tuple(f for f in FIELD_UNITS if f in names)

    def fields_at(self, step: int) -> tuple[str, ...]:
        due = set(self.fields) if step in self.steps else set()
        for steps, fields in self.extra:
            if step in steps:
                due |= set(fields)
        return tuple(f for f in FIELD_UNITS if f in due)


@eqx.filter_jit
def compute_frame(sim: Simulation, state: State, fields: tuple[str, ...], with_energies: bool):
    """The requested fields and energies of one state (jit; only these are computed)."""
    model, lattice = sim.model, sim.lattice
    out = {}
    if "u" in fields:
        out["u"] = state.u
    if "v" in fields:
        out["v"] = state.v
    if "damage" in fields:
        out["damage"] = node_damage(model, lattice, state.intact, state.history)
    if "W" in fields:
        out["W"] = strain_energy_density(model, lattice, state.u, state.intact, state.history)
    if "Z" in fields:
        out["Z"] = strain_concentration(model, lattice, state.u, state.intact)
    if with_energies:
        e = energies(sim, state)
        e["failure"], e["process_zone"] = failure_and_process_zone(
            model, lattice, state.intact, state.history
        )
        out["energies"] = e
    return out


@eqx.filter_jit
def _balance(e: dict):
    """(residual, energy scale K + E + D + |W_ext|) of an energies dict (JAX or NumPy)."""
    return e["residual"], e["kinetic"] + e["elastic"] + e["damage"] + abs(e["external_work"])


@eqx.filter_jit
def _energy_check(sim: Simulation, state: State):
    return _balance(energies(sim, state))


class Solution(eqx.Module):
    """Saved frames: times (s) of all frames, energies {name: [n_frames]}, and per field
    fields {name: [n_saved, ...]} saved at field_times {name: [n_saved]} (s)."""

    times: np.ndarray
    steps: np.ndarray
    fields: dict
    field_times: dict
    energies: dict
    state: State  # final state
    # wall_time: whole solve (s); compile_time: chunks whose scan length was new (compile
    # plus run); ms_per_step: the other chunks' time per step (steady state, no saves).
    wall_time: float
    compile_time: float
    ms_per_step: float


def _progress_printer(stream=sys.stderr):
    start = _time.perf_counter()

    interactive = stream.isatty()

    def report(step, n_steps, t):
        elapsed = _time.perf_counter() - start
        rate = elapsed / max(step, 1)
        eta = rate * (n_steps - step)
        stream.write(
            ("\r" if interactive else "") + f"  t = {t * 1e6:9.2f} us  step {step:>7d}/{n_steps}  "
            f"({100 * step / max(n_steps, 1):5.1f}%)  {1e3 * rate:7.2f} ms/step  ETA {eta:6.1f} s"
        )
        if step >= n_steps or not interactive:
            stream.write("\n")
        stream.flush()

    return report


def _chunk_ends(save_steps, n_steps: int, check_every: int) -> list[int]:
    """Chunk boundaries: every save step, with each gap split into equal chunks <= check_every.

    Equal chunks keep the number of distinct scan lengths (hence compilations) small.
    """
    ends = []
    previous = 0
    for stop in sorted({s for s in save_steps if s > 0} | {n_steps}):
        gap = stop - previous
        pieces = -(-gap // check_every)
        size = -(-gap // pieces)
        ends.extend(range(previous + size, stop, size))
        ends.append(stop)
        previous = stop
    return ends


def solve(
    sim: Simulation,
    state: State,
    n_steps: int,
    saveat: SaveAt,
    *,
    on_frame: Callable[[float, dict], None] | None = None,
    energy_tolerance: float = 0.05,
    check_every: int = 100,
    progress: bool | Callable = False,
    keep_frames: bool = True,
) -> Solution:
    """Advance `state` by n_steps, saving at saveat.steps (relative to state.step = 0).

    Steps run in jit-compiled `lax.scan` chunks of at most `check_every` steps. After
    each chunk: a non-finite state raises SimulationError naming the step and time,
    and if energy_tolerance > 0, |residual| > energy_tolerance x (K + E + D + |W_ext|)
    raises SimulationError (the signature of an unstable time step). The caller's
    `state` is left intact (no buffers are donated: the chunk's start state is kept to
    name the first non-finite step exactly by re-running that chunk).
    With keep_frames=False, frames only go to `on_frame` (for long runs written to disk).
    """
    dt = float(sim.dt)
    save_steps = [s for s in saveat.all_steps if s <= n_steps]
    save_set = set(save_steps)
    report = _progress_printer() if progress is True else (progress or None)
    times, frames = [], []
    t_start = _time.perf_counter()
    compile_time = 0.0
    step0 = int(state.step)
    current = 0
    compiled_lengths: set[int] = set()
    steady_time, steady_steps = 0.0, 0

    def save(st):
        due = saveat.fields_at(int(st.step) - step0)
        frame = jax.device_get(compute_frame(sim, st, due, saveat.energies))
        times.append(float(st.time))
        if keep_frames:
            frames.append(frame)
        if on_frame is not None:
            on_frame(float(st.time), frame)
        return frame

    if save_steps and save_steps[0] == 0:
        save(state)
    targets = _chunk_ends(save_steps, n_steps, check_every)
    for target in targets:
        chunk = target - current
        t0 = _time.perf_counter()
        start, state = state, advance(sim, state, chunk)
        bad = int(state.nonfinite_step)  # blocks until the chunk is done
        if chunk in compiled_lengths:
            steady_time += _time.perf_counter() - t0
            steady_steps += chunk
        else:  # this call compiled a new scan length
            compile_time += _time.perf_counter() - t0
            compiled_lengths.add(chunk)
        if bad >= 0:
            bad = int(first_nonfinite_step(sim, start, chunk))  # the exact step
            raise SimulationError(
                f"non-finite state at step {bad - step0} (t = {(bad - step0) * dt:.6g} s, "
                f"dt = {dt:.4g} s). The time step is probably above the stability limit "
                "(pdfrac_jax.stable_time_step), or the load is unphysically large."
            )
        frame = save(state) if target in save_set else None
        if energy_tolerance > 0 and sim.track_energy:
            if frame is not None and "energies" in frame:  # reuse the frame's energies
                residual, scale = (float(x) for x in _balance(frame["energies"]))
            else:
                residual, scale = (float(x) for x in _energy_check(sim, state))
            if scale > 0 and abs(residual) > energy_tolerance * scale:
                raise SimulationError(
                    f"energy balance broken at step {target} (t = {target * dt:.6g} s): "
                    f"residual {residual:.4g} vs energy scale {scale:.4g} (tolerance "
                    f"{energy_tolerance}). This is the signature of an unstable time step "
                    f"(dt = {dt:.4g} s); reduce dt or raise time.energy_tolerance."
                )
        current = target
        if report is not None:
            report(current, n_steps, current * dt)
    fields, field_times = {}, {}
    for name in saveat.all_fields:
        kept = [(t, f[name]) for t, f in zip(times, frames, strict=False) if name in f]
        if kept:
            field_times[name] = np.asarray([t for t, _ in kept])
            fields[name] = np.stack([v for _, v in kept])
    energy = {}
    if saveat.energies and frames:
        energy = {k: np.asarray([f["energies"][k] for f in frames]) for k in ENERGY_NAMES}
    return Solution(
        times=np.asarray(times),
        steps=np.asarray([s for s in save_steps]),
        fields=fields,
        field_times=field_times,
        energies=energy,
        state=state,
        wall_time=_time.perf_counter() - t_start,
        compile_time=compile_time,
        ms_per_step=1e3 * steady_time / steady_steps if steady_steps else float("nan"),
    )
