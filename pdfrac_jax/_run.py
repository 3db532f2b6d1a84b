"""Host-side driver: chunks of jit-compiled steps between save points, saves, run-time checks."""

import sys
import time as _time
from collections.abc import Callable

import equinox as eqx
import jax
import numpy as np

from ._errors import SimulationError
from ._jit import dispatch_jit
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


def _frame(sim: Simulation, state: State, fields: tuple[str, ...], with_energies: bool):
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


compute_frame = dispatch_jit(_frame, light=True)


def _balance(e: dict):
    """(residual, energy scale K + E + D + |W_ext|) of an energies dict (JAX or NumPy)."""
    return e["residual"], e["kinetic"] + e["elastic"] + e["damage"] + abs(e["external_work"])


_energy_check_async = dispatch_jit(light=True)(lambda sim, state: _balance(energies(sim, state)))


class Solution(eqx.Module):
    """Saved frames: times (s) of all frames, energies {name: [n_frames]}, and per field
    fields {name: [n_saved, ...]} saved at field_times {name: [n_saved]} (s)."""

    times: np.ndarray
    steps: np.ndarray
    fields: dict
    field_times: dict
    energies: dict
    state: State  # final state
    # wall_time: whole solve (s); compile_time: the calls that compiled a new scan length
    # (the steps themselves then run queued); ms_per_step: completion-to-completion time
    # per step of the other chunks (steady state, including the saved frames' compute).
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

    Steps run in jit-compiled `lax.scan` chunks of at most `check_every` steps, cut at
    every save step; each chunk is queued before the previous chunk's frame is written.
    After each chunk a non-finite state raises SimulationError naming the first bad step
    and its time. If energy_tolerance > 0, |residual| > energy_tolerance x (K + E + D +
    |W_ext|) raises SimulationError (the signature of an unstable time step); it is
    checked at every frame with energies and otherwise every `check_every` steps. The
    caller's `state` is left intact (no buffers are donated: a chunk's start state is
    kept to locate a non-finite step exactly by re-running that chunk).
    With keep_frames=False, frames only go to `on_frame` (for long runs written to disk).
    """
    dt = float(sim.dt)
    save_steps = [s for s in saveat.all_steps if s <= n_steps]
    save_set = set(save_steps)
    report = _progress_printer() if progress is True else (progress or None)
    check_energy = energy_tolerance > 0 and sim.track_energy
    times, frames = [], []
    t_start = _time.perf_counter()
    step0 = int(state.step)
    compiled_lengths: set[int] = set()
    clock = dict(compile=0.0, steady=0.0, steady_steps=0, last_done=None)

    def keep(frame, t):
        times.append(t)
        if keep_frames:
            frames.append(frame)
        if on_frame is not None:
            on_frame(t, frame)

    def finish(job):
        """Host side of a queued chunk: wait for it, check it, write its frame."""
        bad = int(job["state"].nonfinite_step)  # waits for the chunk
        done = _time.perf_counter()
        if not job["compiled"] and clock["last_done"] is not None:
            # Completion to completion: the chunk's device time (plus its frame's).
            clock["steady"] += done - max(clock["last_done"], job["queued"])
            clock["steady_steps"] += job["chunk"]
        clock["last_done"] = done
        target = job["target"]
        if bad >= 0:
            bad = int(first_nonfinite_step(sim, job["start"], job["chunk"]))  # the exact step
            raise SimulationError(
                f"non-finite state at step {bad - step0} (t = {(bad - step0) * dt:.6g} s, "
                f"dt = {dt:.4g} s). The time step is probably above the stability limit "
                "(pdfrac_jax.stable_time_step), or the load is unphysically large."
            )
        frame = None
        if job["frame"] is not None:
            frame = jax.device_get(job["frame"])
            keep(frame, float(job["state"].time))
        balance = None
        if frame is not None and "energies" in frame:  # the frame's energies serve the check
            balance = _balance(frame["energies"])
        elif job["check"] is not None:
            balance = jax.device_get(job["check"])
        if check_energy and balance is not None:
            residual, scale = (float(x) for x in balance)
            if scale > 0 and abs(residual) > energy_tolerance * scale:
                raise SimulationError(
                    f"energy balance broken at step {target} (t = {target * dt:.6g} s): "
                    f"residual {residual:.4g} vs energy scale {scale:.4g} (tolerance "
                    f"{energy_tolerance}). This is the signature of an unstable time step "
                    f"(dt = {dt:.4g} s); reduce dt or raise time.energy_tolerance."
                )
        if report is not None:
            report(target, n_steps, target * dt)

    if save_steps and save_steps[0] == 0:
        first = compute_frame(sim, state, saveat.fields_at(0), saveat.energies)
        keep(jax.device_get(first), float(state.time))
    # Each chunk is queued (JAX's asynchronous dispatch) before the previous one's
    # frame is fetched and written, so host work and compilation overlap the steps.
    pending = None
    current, last_check = 0, 0
    for target in _chunk_ends(save_steps, n_steps, check_every):
        chunk = target - current
        t0 = _time.perf_counter()
        start, state = state, advance(sim, state, chunk)
        compiled = chunk not in compiled_lengths
        if compiled:  # the call returned after compiling the new scan length
            clock["compile"] += _time.perf_counter() - t0
            compiled_lengths.add(chunk)
        frame = None
        if target in save_set:
            frame = compute_frame(sim, state, saveat.fields_at(target), saveat.energies)
        frame_checks = frame is not None and saveat.energies  # its energies serve the check
        check = None
        due = target - last_check >= check_every or target == n_steps
        if check_energy and due and not frame_checks:
            check = _energy_check_async(sim, state)
        if check is not None or frame_checks:
            last_check = target
        job = dict(
            start=start,
            state=state,
            target=target,
            chunk=chunk,
            frame=frame,
            check=check,
            compiled=compiled,
            queued=_time.perf_counter(),
        )
        if pending is not None:
            finish(pending)
        pending = job
        current = target
    if pending is not None:
        finish(pending)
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
        compile_time=clock["compile"],
        ms_per_step=(
            1e3 * clock["steady"] / clock["steady_steps"] if clock["steady_steps"] else float("nan")
        ),
    )
