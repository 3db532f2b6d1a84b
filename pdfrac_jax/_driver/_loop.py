"""A single run's program for the chunk loop (`_chunks.py`), and its Solution."""

import dataclasses
import sys
import time as _time

import jax
import numpy as np

from .._errors import SimulationError
from .._fields import ENERGY_NAMES
from .._runfile import H5Writer
from .._runfile._reader import reactions_by_name
from .._runfile._writer import reaction_labels
from .._state import State
from .._stepper import Simulation, advance, first_nonfinite_step
from ._checks import (
    ENERGY_CHECK_FROM,
    balance,
    check_energies_finite,
    check_start_finite,
    energy_check,
)
from ._chunks import ChunkClock, chunk_ends, drive_chunks, interruption
from ._frames import _frame_program
from ._saveat import SaveAt
from ._solution import Solution


def host_state(state: State) -> dict:
    """The state's arrays on the host, by State field name (what a restart point keeps)."""
    state = jax.device_get(state)
    return {f.name: getattr(state, f.name) for f in dataclasses.fields(state)}


def _progress_printer(stream=sys.stderr):
    """A progress line: rate and ETA from the steps after the first report (whose chunk
    held the compilation); a line at most every 10 s when stderr is not a terminal."""
    interactive = stream.isatty()
    first: dict = {}
    last_line = [-np.inf]

    def report(step, n_steps, t):
        now = _time.perf_counter()
        if not first:
            first.update(time=now, step=step)
        steps = step - first["step"]
        if steps > 0:
            rate = (now - first["time"]) / steps
            timing = f"{1e3 * rate:7.2f} ms/step  ETA {rate * (n_steps - step):6.1f} s"
        done = step >= n_steps
        if steps <= 0:
            timing = "" if done else "  (first chunk: the rate comes with the next)"
        if not interactive and not done and now - last_line[0] < 10.0:
            return
        last_line[0] = now
        stream.write(
            ("\r" if interactive else "") + f"  t = {t * 1e6:9.2f} us  step {step:>7d}/{n_steps}  "
            f"({100 * step / max(n_steps, 1):5.1f}%)  {timing}"
        )
        if done or not interactive:
            stream.write("\n")
        stream.flush()

    return report


@dataclasses.dataclass
class _RunProgram:
    """A single run's side of the chunk loop (see `_chunks.py`): a non-finite state or a
    broken energy balance raises, frames go to the writer and `on_frame`. `step0`: the
    step count of the run's start state."""

    sim: Simulation
    saveat: SaveAt
    on_frame: object
    energy_tolerance: float
    keep_frames: bool
    writer: H5Writer | None
    report: object
    n_steps: int
    step0: int
    stop: object
    advance_steps: object
    times: list = dataclasses.field(default_factory=list)
    frames: list = dataclasses.field(default_factory=list)
    steps: list = dataclasses.field(default_factory=list)
    clock: ChunkClock = dataclasses.field(default_factory=ChunkClock)

    def __post_init__(self):
        self.dt = float(self.sim.dt)
        self.check_energy = self.energy_tolerance > 0 and self.sim.track_energy

    def advance(self, state, n):
        return self.advance_steps(self.sim, state, n)

    def frame(self, state, target):
        return _frame_program(self.sim, state, self.saveat.fields_at(target), self.saveat.energies)

    def balance(self, state):
        return energy_check(self.sim, state)

    def first_frame(self, state):
        self.keep(jax.device_get(self.frame(state, 0)), float(state.time), 0)

    def keep(self, frame, t, at_step):
        """A frame on the host: its energies checked, then kept, written, handed on."""
        if "energies" in frame:
            check_energies_finite(frame["energies"], at_step, self.dt)
        self.times.append(t)
        self.steps.append(at_step)
        if self.keep_frames:
            self.frames.append(frame)
        if self.writer is not None:
            self.writer.write_frame(t, frame)
        if self.on_frame is not None:
            self.on_frame(t, frame)

    def finish(self, chunk):
        """Host side of a queued chunk: wait for it, check it, write its frame."""
        dt, target = self.dt, chunk.target
        bad = int(chunk.state.nonfinite_step)  # waits for the chunk
        self.clock.finished(chunk)
        if bad >= 0:
            bad = int(first_nonfinite_step(self.sim, chunk.start, chunk.length)) - self.step0
            raise SimulationError(
                f"non-finite state at step {bad} (t = {bad * dt:.6g} s, "
                f"dt = {dt:.4g} s). The time step is probably above the stability limit "
                "(pdfrac_jax.stable_time_step), or the load is unphysically large."
            )
        frame = None
        if chunk.frame is not None:
            frame = jax.device_get(chunk.frame)
            self.keep(frame, float(chunk.state.time), target)
        totals = None
        if frame is not None and "energies" in frame:  # the frame's energies serve the check
            totals = balance(frame["energies"])
        elif chunk.check is not None:
            totals = jax.device_get(chunk.check)
            check_energies_finite(
                dict(zip(("residual", "energy scale"), totals, strict=True)), target, dt
            )
        if self.check_energy and totals is not None and target >= ENERGY_CHECK_FROM:
            residual, scale = (float(x) for x in totals)
            if scale > 0 and abs(residual) > self.energy_tolerance * scale:
                raise SimulationError(
                    f"energy balance broken at step {target} (t = {target * dt:.6g} s): "
                    f"residual {residual:.4g} vs energy scale {scale:.4g} (tolerance "
                    f"{self.energy_tolerance}). This is the signature of an unstable time "
                    f"step (dt = {dt:.4g} s); reduce dt or raise time.energy_tolerance."
                )
        if self.report is not None:
            self.report(target, self.n_steps, target * dt)

    def restart_point(self, state, target):
        if self.writer is not None:
            self.writer.write_restart(host_state(state))

    def interrupted(self, target):
        raise interruption(self.stop, target, self.n_steps, self.dt, self.writer)


def run_chunks(
    sim: Simulation,
    state: State,
    n_steps: int,
    saveat: SaveAt,
    on_frame,
    energy_tolerance: float,
    check_every: int,
    progress,
    keep_frames: bool,
    *,
    writer: H5Writer | None = None,
    done: int = 0,
    stop=None,
    restart_every: float | None = None,
    advance_steps=advance,
) -> Solution:
    """A single run through the chunk loop. `done`: steps already run (a resumed run
    starts after them, on the same chunk boundaries as the uninterrupted run, hence the
    same arithmetic); advance_steps(sim, state, n): the program that runs a chunk
    (`advance`, or its sharded form for a grid split over devices)."""
    save_steps = [s for s in saveat.all_steps if s <= n_steps]
    report = _progress_printer() if progress is True else (progress or None)
    t_start = _time.perf_counter()
    program = _RunProgram(
        sim=sim,
        saveat=saveat,
        on_frame=on_frame,
        energy_tolerance=energy_tolerance,
        keep_frames=keep_frames,
        writer=writer,
        report=report,
        n_steps=n_steps,
        step0=int(state.step) - done,
        stop=stop,
        advance_steps=advance_steps,
    )
    clock = program.clock
    check_start_finite(state)
    state = drive_chunks(
        program,
        state,
        ends=chunk_ends(save_steps, n_steps, check_every),
        save_steps=set(save_steps),
        n_steps=n_steps,
        check_every=check_every,
        check_energy=program.check_energy,
        frame_energies=saveat.energies,
        clock=clock,
        done=done,
        stop=stop,
        restart_every=restart_every,
    )
    times, frames, steps = program.times, program.frames, program.steps
    fields, field_times = {}, {}
    for name in saveat.all_fields:
        kept = [(t, f[name]) for t, f in zip(times, frames, strict=False) if name in f]
        if kept:
            field_times[name] = np.asarray([t for t, _ in kept])
            fields[name] = np.stack([v for _, v in kept])
    energy = {}
    if saveat.energies and frames:
        energy = {k: np.asarray([f["energies"][k] for f in frames]) for k in ENERGY_NAMES}
    reactions = {}
    if (sim.motions or sim.impactors) and saveat.energies and frames:
        table = {
            key: np.stack([f["reactions"][key] for f in frames])
            for key in ("force", "displacement")
        }
        reactions = reactions_by_name({**table, **reaction_labels(sim)})
    return Solution(
        times=np.asarray(times),
        steps=np.asarray(steps),
        fields=fields,
        field_times=field_times,
        energies=energy,
        state=state,
        wall_time=_time.perf_counter() - t_start,
        compile_time=clock.compile,
        ms_per_step=clock.ms_per_step,
        reactions=reactions,
    )
