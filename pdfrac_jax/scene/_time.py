"""[time]: the time span and how it is crossed, by steps of velocity Verlet (the time
step's policy and the save times it must hit) or by equilibria at load times."""

import math
import warnings

import numpy as np

from .._errors import SceneError
from ._schedule import common_period
from ._schema import Spec, check_choice
from ._specs import check_positive, require

SCHEMES = ("dynamic", "quasi_static")


class TimeSpec(Spec):
    """Time span and how it is crossed.

    scheme "dynamic" (default): velocity Verlet to `end`. dt defaults to `safety` times
    the exact stability limit; a dt above the limit is refused unless
    allow_unstable_dt. energy_tolerance: a run stops when |residual| exceeds it times
    the largest energy seen (set 0 to disable).
    scheme "quasi_static": equilibria at load times (s) of the conditions' and loads'
    time functions, from t = 0: `load_steps` equal steps to `end`, or the increasing
    `load_times` (<= end); after each, bonds past their threshold break and the load
    time is solved again, at most `max_rounds` times (`pdfrac_jax.quasi_static`).
    """

    section = "time"
    quiet_defaults = ("scheme", "max_rounds")
    end: float
    scheme: str = "dynamic"
    dt: float | None = None
    safety: float = 0.9
    allow_unstable_dt: bool = False
    energy_tolerance: float = 0.05
    check_every: int = 100
    load_steps: int | None = None
    load_times: tuple[float, ...] | None = None
    max_rounds: int = 50

    def validate(self):
        check_positive("time.end", self.end, "s")
        check_choice("time.scheme", self.scheme, SCHEMES)
        if self.dt is not None:
            check_positive("time.dt", self.dt, "s")
        require(
            0 < self.safety <= 1,
            f"time.safety = {self.safety!r} must lie in (0, 1]; it multiplies the stability limit.",
        )
        require(
            self.energy_tolerance >= 0,
            f"time.energy_tolerance = {self.energy_tolerance!r} must be >= 0 (0 disables).",
        )
        require(
            self.check_every >= 1,
            f"time.check_every = {self.check_every!r} must be a positive number of steps.",
        )
        if self.scheme == "quasi_static":
            self._validate_load_times()
        else:
            for key in ("load_steps", "load_times"):
                require(
                    getattr(self, key) is None,
                    f"time.{key} is read only with scheme = 'quasi_static'; add that, or "
                    f"remove {key}.",
                )

    def _validate_load_times(self) -> None:
        require(
            self.dt is None,
            f"time.dt = {self.dt!r}: a quasi-static scene takes no time steps; remove dt "
            "(its load times are load_steps or load_times).",
        )
        require(
            (self.load_steps is None) != (self.load_times is None),
            "time: a quasi-static scene needs either load_steps (equal steps to time.end) "
            "or load_times (s), one of them.",
        )
        if self.load_steps is not None:
            require(
                1 <= self.load_steps <= 100_000,
                f"time.load_steps = {self.load_steps!r} must be an integer in 1..100000.",
            )
        else:
            times = np.asarray(self.load_times, float)
            require(
                1 <= times.size <= 100_000
                and bool(np.all(np.isfinite(times)))
                and bool(np.all(np.diff(times) > 0))
                and times[0] > 0
                and times[-1] <= self.end * (1 + 1e-12),
                f"time.load_times = {list(self.load_times)[:6]}: give 1 to 100000 times "
                f"increasing from above 0 to at most time.end = {self.end!r} s.",
            )
        require(
            self.max_rounds >= 1,
            f"time.max_rounds = {self.max_rounds!r} must be >= 1 (equilibria per load time).",
        )

    @property
    def quasi_static(self) -> bool:
        return self.scheme == "quasi_static"

    def equilibrium_times(self) -> tuple[float, ...]:
        """A quasi-static scene's equilibria (s): t = 0, then its load times."""
        if self.load_times is not None:
            return (0.0, *(float(t) for t in self.load_times))
        return tuple(float(t) for t in np.linspace(0.0, self.end, self.load_steps + 1))


def check_quasi_static(scene) -> None:
    """Refuse, in one line, what a quasi-static scene cannot hold (before any build)."""
    if not scene.time.quasi_static:
        return
    fix = "or make time.scheme 'dynamic'"
    for i, motion in enumerate(scene.motion):
        require(
            motion.kind == "displacement",
            f"motion[{i}].kind = {motion.kind!r}: at equilibrium a grip is a displacement; "
            f"give kind = 'displacement' (the value in m), {fix}.",
        )
    require(
        scene.contact is None and not scene.impactor,
        f"[contact] and [[impactor]] are not solved quasi-statically yet; remove them, {fix}.",
    )
    require(
        scene.model.degradation != "time_integrated",
        "model.degradation = 'time_integrated' integrates over time, which load steps do not "
        f"have; use 'instant_break', 'max_strain' or 'elastic', {fix}.",
    )
    require(
        scene.initial.velocity is None and not scene.initial.parts,
        f"initial velocities have no meaning at equilibrium; remove them, {fix}.",
    )
    out = scene.output
    require(
        out.every is None and out.times is None and not out.extra,
        "output.every, output.times and [[output.extra]]: a quasi-static scene saves its "
        "fields at every load time; remove them (output.fields says which).",
    )


def requested_times(scene) -> list[float]:
    """The end and every save time or period the scene asks for (s)."""
    out = scene.output
    times = [scene.time.end]
    for schedule in (out, *out.extra):
        if schedule.every is not None:
            times.append(schedule.every)
        times.extend(t for t in schedule.times or () if t > 0)
    return times


def time_step(scene, dt_limit: float) -> float:
    """The scene's dt (s): time.dt, checked against the limit, or the largest dt <=
    safety x limit on which the end and every save time fall exactly."""
    t = scene.time
    if t.dt is None:
        # The largest dt <= safety x limit on which the end and every save time fall
        # on a step exactly; when that needs dt below half the safe one, the safe dt.
        safe = t.safety * dt_limit
        period = common_period(requested_times(scene))
        if period is not None and period >= 0.5 * safe:
            return period / math.ceil(period / safe - 1e-9)
        return safe
    if t.dt > dt_limit and not t.allow_unstable_dt:
        raise SceneError(
            f"time.dt = {t.dt:.4g} s exceeds the stability limit {dt_limit:.4g} s of "
            f"velocity Verlet on this lattice; use dt <= {dt_limit:.4g} (or omit dt for "
            f"{t.safety} x limit), or set time.allow_unstable_dt = true to experiment."
        )
    return t.dt


def warn_inexact_times(scene, dt: float, n_steps: int) -> None:
    """Say when the steps cannot land on a requested time (the run file's /time holds
    the times used)."""
    missed = []
    if abs(n_steps * dt - scene.time.end) > 1e-6 * scene.time.end:
        missed.append(f"time.end = {scene.time.end:.6g} s -> {n_steps * dt:.6g} s")
    for schedule in (scene.output, *scene.output.extra):
        missed += schedule.missed(dt)
    if missed:
        warnings.warn(
            f"with dt = {dt:.6g} s the steps miss requested times ({'; '.join(missed[:4])}"
            f"{'; ...' if len(missed) > 4 else ''}); frames are saved at the nearest steps "
            "(the run file's /time holds them). Omit time.dt, or give a dt that divides "
            "them.",
            stacklevel=3,
        )
