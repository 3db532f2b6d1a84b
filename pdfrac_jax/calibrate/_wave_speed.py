"""Wave speeds measured in a simulation: the check that a calibration holds in the dynamics.

A plane pulse u = A exp(-((x - x0)/w)^2) e (e = e_x for a P wave, e_y for an S wave), at
rest, splits into two halves running at +-c. The speed is read from the times at which
the right-running peak passes two probes on the plate's mid-line (parabolic
interpolation of the sampled signal); the plate is tall enough that waves from its top
and bottom edges reach the mid-line only after the peak has passed.
"""

import jax
import jax.numpy as jnp
import numpy as np

from .._degradation import NoDegradation
from .._geometry import Rectangle
from .._initial import initial_state
from .._lattice import build_lattice
from .._model import Model
from .._stability import long_wave_speeds, stable_time_step
from .._stepper import Simulation, advance
from ._lattice_properties import patch_lattice


def _peak_time(t, s):
    i = int(np.argmax(s))
    if 0 < i < len(s) - 1:
        a, b, c = s[i - 1], s[i], s[i + 1]
        shift = 0.5 * (a - c) / (a - 2 * b + c)
        return t[i] + shift * (t[1] - t[0])
    return t[i]


def measured_wave_speed(
    model: Model,
    spacing: float,
    horizon: float,
    kind: str = "P",
    *,
    width: float | None = None,
    probes: tuple[float, float] | None = None,
    dtype=jnp.float64,
) -> dict:
    """Run the pulse test; returns speed (m/s) from the two probes and the arrival times."""
    h = spacing
    w = 7 * horizon if width is None else width
    x0 = 4 * w
    d1, d2 = probes or (1.5 * w, 4 * w)
    length = x0 + d2 + 4 * w
    model = Model(model.potential, model.density, model.influence, NoDegradation())
    # The free top and bottom edges radiate (P waves first): keep the mid-line clear of them
    # until the pulse's tail has passed the far probe.
    speeds = long_wave_speeds(model, patch_lattice(spacing, horizon, 2, dtype))
    c_p, c_s = (float(c) for c in speeds)
    c = c_p if kind == "P" else c_s
    height = 2.0 * 1.1 * (c_p / c) * (d2 + 2 * w)
    lattice = build_lattice(Rectangle((0.0, 0.0), (length, height)), h, horizon, dtype=dtype)
    dt = 0.5 * float(stable_time_step(model, lattice))
    sim = Simulation(model, lattice, (), jnp.asarray(dt, dtype), track_energy=False)
    x, y = lattice.coordinates()
    X = np.meshgrid(x, y, indexing="ij")[0]
    comp = 0 if kind == "P" else 1
    u0 = np.zeros((2,) + lattice.shape)
    u0[comp] = 1e-6 * np.exp(-(((X - x0) / w) ** 2))
    state = initial_state(sim, jnp.asarray(u0, dtype))
    j = len(y) // 2
    cols = [int(np.argmin(np.abs(x - (x0 + d)))) for d in (d1, d2)]
    t_end = (d2 + 2 * w) / c
    n = int(np.ceil(t_end / dt))
    chunk = 4
    times, signals = [0.0], [np.asarray(state.u[comp][cols, j])]
    for _ in range(n // chunk):
        state = advance(sim, state, chunk)
        times.append(float(state.time))
        signals.append(np.asarray(jax.device_get(state.u[comp][cols, j])))
    times, signals = np.asarray(times), np.asarray(signals)
    t1 = _peak_time(times, signals[:, 0])
    t2 = _peak_time(times, signals[:, 1])
    xp = x[cols]
    return dict(
        speed=(xp[1] - xp[0]) / (t2 - t1),
        arrival_times=(t1, t2),
        probe_distances=(xp[0] - x0, xp[1] - x0),
        dt=dt,
        steps=n,
    )
