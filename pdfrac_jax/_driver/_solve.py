"""The driver: a Setup run in chunks of jit-compiled steps between save points, with checks."""

import contextlib
import sys
import time as _time
from collections.abc import Callable

import jax
import numpy as np

from .._errors import SimulationError
from .._fields import ENERGY_NAMES
from .._jit import dispatch_jit
from .._runfile import H5Writer
from .._state import State
from .._stepper import Simulation, advance, energies, first_nonfinite_step
from .._version import __version__
from ._frames import _frame_program
from ._saveat import SaveAt
from ._setup import Setup
from ._solution import Solution


def _balance(e: dict):
    """(residual, energy scale K + E + D + |W_ext|) of an energies dict (JAX or NumPy)."""
    return e["residual"], e["kinetic"] + e["elastic"] + e["damage"] + abs(e["external_work"])


_energy_check = dispatch_jit(light=True)(lambda sim, state: _balance(energies(sim, state)))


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
    setup: Setup,
    *,
    state: State | None = None,
    n_steps: int | None = None,
    saveat: SaveAt | None = None,
    energy_tolerance: float | None = None,
    check_every: int | None = None,
    on_frame: Callable[[float, dict], None] | None = None,
    output: str | None = None,
    progress: bool | Callable = False,
    keep_frames: bool | None = None,
) -> Solution:
    """Run a Setup: the one entry point from a built scene to its result.

    Steps run in jit-compiled `lax.scan` chunks of at most `check_every` steps, cut at
    every save step; each chunk is queued before the previous chunk's frame is written.

    Arguments:
        setup: what to run (`Scene.build()` or `Setup.from_simulation`).
        state, n_steps, saveat, energy_tolerance, check_every: override the Setup's
            (saveat.steps count from the start state; energy_tolerance 0 disables the
            energy check).
        on_frame: called as on_frame(t, frame) with each frame on the host (t in s).
        output: an HDF5 run file to stream the frames to (+ an XDMF sidecar).
        progress: print a progress line to stderr (or a callable(step, n_steps, t)).
        keep_frames: keep the frames in the Solution (default: unless `output`).

    Returns:
        A Solution with the saved frames, the final state and timings.

    Raises:
        SimulationError: the state became non-finite (naming the first bad step and
            its time), or |residual| exceeded energy_tolerance x (K + E + D + |W_ext|),
            the signature of an unstable time step; checked at every frame with
            energies and otherwise every `check_every` steps.

    The caller's state is left intact (no buffers are donated: a chunk's start state is
    kept to locate a non-finite step exactly by re-running that chunk).
    """
    sim = setup.simulation
    state = setup.state if state is None else state
    n_steps = setup.n_steps if n_steps is None else n_steps
    saveat = setup.saveat if saveat is None else saveat
    energy_tolerance = setup.energy_tolerance if energy_tolerance is None else energy_tolerance
    check_every = setup.check_every if check_every is None else check_every
    keep_frames = output is None if keep_frames is None else keep_frames
    writer = None if output is None else _writer(setup, output)
    with writer or contextlib.nullcontext():
        sink = on_frame
        if writer is not None:

            def sink(t, frame):
                writer.write_frame(t, frame)
                if on_frame is not None:
                    on_frame(t, frame)

        solution = _solve(
            sim,
            state,
            n_steps,
            saveat,
            sink,
            energy_tolerance,
            check_every,
            progress,
            keep_frames,
        )
        if writer is not None:
            timings = dict(
                wall_time_s=solution.wall_time,
                compile_time_s=solution.compile_time,
                n_steps=n_steps,
            )
            writer.close(attrs=timings)
    return solution


def _writer(setup: Setup, output: str) -> H5Writer:
    """The run file for a Setup: its scene's TOML and title (if any) and its parameters."""
    scene = setup.scene
    return H5Writer(
        output,
        scene_toml="" if scene is None else scene.to_toml(),
        title="" if scene is None else scene.title,
        version=__version__,
        lattice=setup.simulation.lattice,
        parameters=setup.parameters(),
    )


def _solve(
    sim: Simulation,
    state: State,
    n_steps: int,
    saveat: SaveAt,
    on_frame,
    energy_tolerance: float,
    check_every: int,
    progress,
    keep_frames: bool,
) -> Solution:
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
        first = _frame_program(sim, state, saveat.fields_at(0), saveat.energies)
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
            frame = _frame_program(sim, state, saveat.fields_at(target), saveat.energies)
        frame_checks = frame is not None and saveat.energies  # its energies serve the check
        check = None
        due = target - last_check >= check_every or target == n_steps
        if check_energy and due and not frame_checks:
            check = _energy_check(sim, state)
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
