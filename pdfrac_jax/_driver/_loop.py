"""The chunk loop: jit-compiled scans between save points, queued ahead of the host work
(frames, checks, restart points, progress) of the chunk before."""

import dataclasses
import sys
import time as _time

import jax
import numpy as np

from .._errors import RunInterrupted, SimulationError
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
    """The chunk loop. `done`: steps already run (a resumed run starts after them, on
    the same chunk boundaries as the uninterrupted run, hence the same arithmetic);
    advance_steps(sim, state, n): the program that runs a chunk (`advance`, or its
    sharded form for a grid split over devices)."""
    dt = float(sim.dt)
    save_steps = [s for s in saveat.all_steps if s <= n_steps]
    save_set = set(save_steps)
    report = _progress_printer() if progress is True else (progress or None)
    check_energy = energy_tolerance > 0 and sim.track_energy
    times, frames, steps = [], [], []
    t_start = _time.perf_counter()
    step0 = int(state.step) - done
    compiled_lengths: set[int] = set()
    clock = dict(compile=0.0, steady=0.0, steady_steps=0, last_done=None)
    last_restart = [_time.monotonic(), done]

    def keep(frame, t, at_step):
        """A frame on the host: its energies checked, then kept, written, handed on."""
        if "energies" in frame:
            check_energies_finite(frame["energies"], at_step, dt)
        times.append(t)
        steps.append(at_step)
        if keep_frames:
            frames.append(frame)
        if writer is not None:
            writer.write_frame(t, frame)
        if on_frame is not None:
            on_frame(t, frame)

    def restart_point(job):
        if writer is not None and last_restart[1] != job["target"]:
            writer.write_restart(host_state(job["state"]))
            last_restart[:] = [_time.monotonic(), job["target"]]

    def finish(job):
        """Host side of a queued chunk: wait for it, check it, write its frame."""
        bad = int(job["state"].nonfinite_step)  # waits for the chunk
        now = _time.perf_counter()
        if not job["compiled"] and clock["last_done"] is not None:
            # Completion to completion: the chunk's device time (plus its frame's).
            clock["steady"] += now - max(clock["last_done"], job["queued"])
            clock["steady_steps"] += job["chunk"]
        clock["last_done"] = now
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
            keep(frame, float(job["state"].time), target)
        totals = None
        if frame is not None and "energies" in frame:  # the frame's energies serve the check
            totals = balance(frame["energies"])
        elif job["check"] is not None:
            totals = jax.device_get(job["check"])
            check_energies_finite(
                dict(zip(("residual", "energy scale"), totals, strict=True)), target, dt
            )
        if check_energy and totals is not None and target >= ENERGY_CHECK_FROM:
            residual, scale = (float(x) for x in totals)
            if scale > 0 and abs(residual) > energy_tolerance * scale:
                raise SimulationError(
                    f"energy balance broken at step {target} (t = {target * dt:.6g} s): "
                    f"residual {residual:.4g} vs energy scale {scale:.4g} (tolerance "
                    f"{energy_tolerance}). This is the signature of an unstable time step "
                    f"(dt = {dt:.4g} s); reduce dt or raise time.energy_tolerance."
                )
        if (
            restart_every is not None
            and target < n_steps
            and _time.monotonic() - last_restart[0] >= restart_every
        ):
            restart_point(job)
        if report is not None:
            report(target, n_steps, target * dt)

    def interrupt(job):
        restart_point(job)
        target = job["target"]
        where = f" (restart point in {writer.path})" if writer is not None else ""
        raise RunInterrupted(
            f"interrupted by {stop.signal_name} at step {target} of {n_steps} "
            f"(t = {target * dt:.6g} s){where}",
            step=target,
            time=target * dt,
            signal_name=stop.signal_name,
        )

    check_start_finite(state)
    if save_steps and save_steps[0] == 0 and done == 0:
        first = jax.device_get(_frame_program(sim, state, saveat.fields_at(0), saveat.energies))
        keep(first, float(state.time), 0)
    # Each chunk is queued (JAX's asynchronous dispatch) before the previous one's
    # frame is fetched and written, so host work and compilation overlap the steps.
    pending = None
    current, last_check = done, done
    for target in _chunk_ends(save_steps, n_steps, check_every):
        if target <= done:
            continue
        chunk = target - current
        t0 = _time.perf_counter()
        start, state = state, advance_steps(sim, state, chunk)
        compiled = chunk not in compiled_lengths
        if compiled:  # the call returned after compiling the new scan length
            clock["compile"] += _time.perf_counter() - t0
            compiled_lengths.add(chunk)
        frame = None
        if target in save_set:
            frame = _frame_program(sim, state, saveat.fields_at(target), saveat.energies)
        frame_checks = frame is not None and saveat.energies  # its energies serve the check
        check = None
        due = target - last_check >= check_every or target == n_steps
        if check_energy and due and not frame_checks:
            check = energy_check(sim, state)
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
            if stop:
                interrupt(pending)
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
    reactions = {}
    if sim.motions and saveat.energies and frames:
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
        compile_time=clock["compile"],
        ms_per_step=(
            1e3 * clock["steady"] / clock["steady_steps"] if clock["steady_steps"] else float("nan")
        ),
        reactions=reactions,
    )
