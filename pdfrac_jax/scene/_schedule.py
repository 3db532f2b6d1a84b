"""The save schedules of a scene: [output] and its [[output.extra]] tables, their steps
for a time step dt, and the requested times that steps cannot hit."""

import math

import numpy as np

from .._fields import FIELDS
from ._schema import Spec, check_choice
from ._specs import check_positive, require


def _check_schedule(spec) -> None:
    """Shared by [output] and [[output.extra]]: known fields, every or times, not both."""
    where = spec.section
    for f in spec.fields:
        check_choice(f"{where}.fields[]", f, tuple(FIELDS))
    require(
        spec.every is None or spec.times is None,
        f"{where}: give either every or times, not both.",
    )
    if spec.every is not None:
        check_positive(f"{where}.every", spec.every, "s")
    for t in spec.times or ():
        require(np.isfinite(t) and t >= 0, f"{where}.times: {t!r} must be a time >= 0 (s).")


def _stride(every: float, dt: float) -> int:
    """Steps between saves for a save period `every` (s): the nearest whole number."""
    return max(1, int(round(every / dt)))


def _schedule_steps(spec, dt: float, n_steps: int) -> np.ndarray:
    """Step indices of a schedule (always including t = 0 and the end)."""
    if spec.times is not None:
        steps = np.round(np.asarray(spec.times) / dt).astype(int)
    elif spec.every is not None:
        steps = np.arange(0, n_steps + 1, _stride(spec.every, dt))
    else:
        steps = np.asarray([0, n_steps])
    steps = np.clip(steps, 0, n_steps)
    return np.unique(np.concatenate([[0], steps, [n_steps]]))


# A run's step counter is an int32 (State.step), and every saved frame is a row of each
# series, a view in the run file and an entry of the XDMF sidecar: both are bounded.
MAX_STEPS = 2**31 - 1
MAX_FRAMES = 100_000


def _schedule_count(spec, dt: float, n_steps: int) -> int:
    """How many frames a schedule saves (an upper bound; t = 0 and the end included),
    without building its steps."""
    if spec.times is not None:
        return len(spec.times) + 2
    if spec.every is not None:
        return n_steps // _stride(spec.every, dt) + 2
    return 2


def check_counts(scene, dt: float, n_steps: int) -> None:
    """Refuse, in one line naming the key and the count, a run of more steps than the
    step counter holds or more frames than a run file keeps."""
    require(
        n_steps <= MAX_STEPS,
        f"time.end = {scene.time.end:.6g} s takes {n_steps} steps of dt = {dt:.4g} s, more "
        f"than the {MAX_STEPS} a run counts; shorten time.end or coarsen the grid.",
    )
    for spec in (scene.output, *scene.output.extra):
        count = _schedule_count(spec, dt, n_steps)
        key = f"{spec.section}.every" if spec.every is not None else f"{spec.section}.times"
        value = spec.every if spec.every is not None else f"[{len(spec.times or ())} times]"
        require(
            count <= MAX_FRAMES,
            f"{key} = {value} saves {count} frames over time.end = {scene.time.end:.6g} s, "
            f"more than the {MAX_FRAMES} a run file keeps; save every "
            f"{scene.time.end / (MAX_FRAMES - 2):.3g} s or more.",
        )


def _schedule_misses(spec, dt: float) -> list[str]:
    """The requested save times (or period) that steps of dt cannot hit, with the ones
    used instead (the same rounding as `_schedule_steps`)."""
    missed = []
    if spec.every is not None:
        used = _stride(spec.every, dt) * dt
        if abs(used - spec.every) > 1e-6 * spec.every:
            missed.append(f"{spec.section}.every = {spec.every:.6g} s -> {used:.6g} s")
    for t in spec.times or ():
        used = round(t / dt) * dt
        if abs(used - t) > 1e-6 * max(t, dt):
            missed.append(f"{spec.section}.times: {t:.6g} s -> {used:.6g} s")
    return missed


class ScheduleSpec(Spec):
    """A further save schedule: `fields` every `every` seconds (or at `times`)."""

    section = "output.extra"
    fields: tuple[str, ...]
    every: float | None = None
    times: tuple[float, ...] | None = None

    def validate(self):
        _check_schedule(self)

    def steps(self, dt: float, n_steps: int) -> np.ndarray:
        return _schedule_steps(self, dt, n_steps)

    def missed(self, dt: float) -> list[str]:
        return _schedule_misses(self, dt)


class OutputSpec(Spec):
    """What to save and when: every `every` seconds (or at `times`), the listed fields.

    `extra` adds schedules, e.g. {every = 5e-6, fields = ["damage"]} for crack tracking.
    Frames at t = 0 and at the end are always saved. Energies go with every frame.
    """

    section = "output"
    every: float | None = None
    times: tuple[float, ...] | None = None
    fields: tuple[str, ...] = ("u", "damage")
    energies: bool = True
    extra: tuple[ScheduleSpec, ...] = ()

    def validate(self):
        _check_schedule(self)

    def steps(self, dt: float, n_steps: int) -> np.ndarray:
        return _schedule_steps(self, dt, n_steps)

    def missed(self, dt: float) -> list[str]:
        return _schedule_misses(self, dt)


def common_period(times: list[float], resolution: float = 1e-12) -> float | None:
    """The largest period (s) of which every time is a whole multiple, on a grid of
    `resolution`; None when a time is not on that grid."""
    ticks = []
    for t in times:
        q = t / resolution
        if abs(q - round(q)) > 1e-6 * q:
            return None
        ticks.append(round(q))
    return math.gcd(*ticks) * resolution
