"""The one chunk loop of runs and sweeps: jit-compiled scans between save points, each
queued (JAX's asynchronous dispatch) before the host work of the chunk before it
(frames, checks, restart points, progress), with restart points every `restart_every`
seconds and a stop at a chunk boundary on SIGINT or SIGTERM.

What a chunk runs and what its host side does belongs to a program (a single run's in
`_loop.py`, a sweep batch's in `pdfrac_jax/_sweep/_run.py`):

  advance(state, n)        the state n steps on (queued, not waited for)
  frame(state, step)       the frame saved at `step` (queued), None where none is saved
  balance(state)           (residual, energy scale) of the state (queued)
  first_frame(state)       keep the frame of the start state (host)
  finish(chunk)            wait for a queued chunk, check it, keep its frame (host)
  restart_point(state, step)  write a restart point at a finished chunk's end (host)
  interrupted(step)        raise RunInterrupted after the restart point at `step`
"""

import dataclasses
import time as _time
from typing import Any

from .._errors import RunInterrupted


def chunk_ends(save_steps, n_steps: int, check_every: int) -> list[int]:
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


@dataclasses.dataclass
class Chunk:
    """A queued chunk: its start and end states, the step it ends at, its length, its
    frame and energy check (device values, None where there is none)."""

    start: Any
    state: Any
    target: int
    length: int
    frame: Any
    check: Any
    compiled: bool
    queued: float


class ChunkClock:
    """Compile time (calls that compiled a new scan length) and the steady rate, timed
    completion to completion, over the chunks that did not compile."""

    def __init__(self):
        self.compile = 0.0
        self.steady = 0.0
        self.steady_steps = 0
        self.last_done = None
        self.lengths: set = set()

    def queued(self, key, since: float) -> bool:
        """Whether the call that just returned compiled (a new key); its time counts."""
        if key in self.lengths:
            return False
        self.compile += _time.perf_counter() - since
        self.lengths.add(key)
        return True

    def finished(self, chunk: Chunk, weight: int = 1) -> None:
        """After waiting for `chunk`: its device time (and its frame's), `weight` runs."""
        now = _time.perf_counter()
        if not chunk.compiled and self.last_done is not None:
            self.steady += now - max(self.last_done, chunk.queued)
            self.steady_steps += chunk.length * weight
        self.last_done = now

    @property
    def ms_per_step(self) -> float:
        return 1e3 * self.steady / self.steady_steps if self.steady_steps else float("nan")


def interruption(stop, target: int, n_steps: int, dt: float, writer, within: str = ""):
    """The RunInterrupted of a run or sweep stopped by `stop`'s signal after the chunk
    ending at `target` (`within`: where in a sweep, e.g. " in batch 2 of 3")."""
    name = stop.signal_name
    where = f" (restart point in {writer.path})" if writer is not None else ""
    return RunInterrupted(
        f"interrupted by {name} at step {target} of {n_steps}{within} "
        f"(t = {target * dt:.6g} s){where}",
        step=target,
        time=target * dt,
        signal_name=name,
    )


def drive_chunks(
    program,
    state,
    *,
    ends: list[int],
    save_steps: set[int],
    n_steps: int,
    check_every: int,
    check_energy: bool,
    frame_energies: bool,
    clock: ChunkClock,
    compile_key=lambda length: length,
    done: int = 0,
    stop=None,
    restart_every: float | None = None,
):
    """Run `program` from `state` (`done` steps in) through the chunks ending at `ends`;
    returns the final state. A frame with energies serves the energy check; otherwise
    the balance alone is checked every `check_every` steps and at the end."""
    if 0 in save_steps and done == 0:
        program.first_frame(state)
    last_restart = [_time.monotonic(), done]

    def restart_point(chunk: Chunk) -> None:
        if last_restart[1] != chunk.target:
            program.restart_point(chunk.state, chunk.target)
            last_restart[:] = [_time.monotonic(), chunk.target]

    def finish(chunk: Chunk) -> None:
        program.finish(chunk)
        if (
            restart_every is not None
            and chunk.target < n_steps
            and _time.monotonic() - last_restart[0] >= restart_every
        ):
            restart_point(chunk)

    pending = None
    current, last_check = done, done
    for target in ends:
        if target <= done:
            continue
        length = target - current
        t0 = _time.perf_counter()
        start, state = state, program.advance(state, length)
        compiled = clock.queued(compile_key(length), t0)
        frame = program.frame(state, target) if target in save_steps else None
        frame_checks = frame is not None and frame_energies
        check = None
        due = target - last_check >= check_every or target == n_steps
        if check_energy and due and not frame_checks:
            check = program.balance(state)
        if check is not None or frame_checks:
            last_check = target
        chunk = Chunk(start, state, target, length, frame, check, compiled, _time.perf_counter())
        if pending is not None:
            finish(pending)
            if stop:
                restart_point(pending)
                program.interrupted(pending.target)
        pending, current = chunk, target
    if pending is not None:
        finish(pending)
    return state
