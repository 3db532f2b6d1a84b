"""Observation records (HDF5) for inverse jobs: what a run is fitted to.

A record holds `/observations/<name>` [n_obs, ...] for some of OBSERVABLES, with
attributes `every` and `n_steps` (steps between observations, steps run), `dt` (s, the
time step they count; older records lack it) and the probe points
`/observations/probe_points` [n, 2] (m). `write_record` makes one from a scene (a
synthetic record, optionally with noise); a record made on another grid (another dt) is
fitted at the same times (`observation_steps`).
"""

from typing import NamedTuple

import h5py
import numpy as np

from .._errors import SceneError
from .._observe import CrackExtent, DamageIntegral, Energy, Probe, observe

OBSERVABLES = ("probe_u", "kinetic", "elastic", "damage_integral", "crack_extent")


class Record(NamedTuple):
    """A record read back: observations {name: [n_obs, ...]}, every, n_steps, the probe
    points [n, 2] (m) and dt (s; None for a record that does not say)."""

    observations: dict
    every: int
    n_steps: int
    probe_points: np.ndarray
    dt: float | None


def observables_for(names, lattice, probe_points):
    """The observe() observables of a record's names on `lattice`."""
    table = {
        "probe_u": lambda: Probe.at(lattice, probe_points, "u"),
        "kinetic": lambda: Energy("kinetic"),
        "elastic": lambda: Energy("elastic"),
        "damage_integral": DamageIntegral,
        "crack_extent": CrackExtent,
    }
    for name in names:
        if name not in table:
            raise SceneError(f"inverse.observables: {name!r} is not one of {OBSERVABLES}.")
    return {name: table[name]() for name in names}


def write_record(path, setup, names, *, every, n_steps, probe_points, noise=0.0, seed=0):
    """A record of `setup`'s observables `names`, with Gaussian noise of relative size
    `noise` (times each series' RMS); returns the noise-free observations."""
    obs = observe(
        setup,
        observables_for(names, setup.simulation.lattice, probe_points),
        every=every,
        n_steps=n_steps,
    )
    rng = np.random.default_rng(seed)
    with h5py.File(path, "w") as f:
        group = f.create_group("observations")
        group.attrs["every"] = every
        group.attrs["n_steps"] = n_steps
        group.attrs["dt"] = float(setup.simulation.dt)
        group.attrs["dt_units"] = "s"
        group.create_dataset("probe_points", data=np.asarray(probe_points, dtype=np.float64))
        for name, value in obs.items():
            value = np.asarray(value, dtype=np.float64)
            rms = np.sqrt(np.mean(value**2))
            group.create_dataset(name, data=value + noise * rms * rng.standard_normal(value.shape))
    return obs


def read_record(path) -> Record:
    """The Record in the file at `path`."""
    try:
        with h5py.File(path, "r") as f:
            group = f["observations"]
            names = [k for k in group if k != "probe_points"]
            dt = group.attrs.get("dt")
            return Record(
                {k: group[k][()] for k in names},
                int(group.attrs["every"]),
                int(group.attrs["n_steps"]),
                group["probe_points"][()],
                None if dt is None else float(dt),
            )
    except (OSError, KeyError) as exc:
        raise SceneError(
            f"record {path!r} cannot be read as an observation record: {exc}"
        ) from None


def observation_steps(record: Record, dt: float) -> tuple[int, int]:
    """(every, n_steps) at time step `dt` (s) that observe the record's times: the same
    as the record's when it says no dt or the same dt, else scaled by its dt / dt, which
    must be a whole number of steps."""
    if record.dt is None or record.dt == dt:
        return record.every, record.n_steps
    ratio = record.dt / dt
    every, n_steps = record.every * ratio, record.n_steps * ratio
    if abs(every - round(every)) > 1e-6 * every or abs(n_steps - round(n_steps)) > 1e-6 * n_steps:
        raise SceneError(
            f"record dt = {record.dt:.6g} s, every = {record.every}: its observations fall "
            f"between the fitting scene's steps of dt = {dt:.6g} s; set time.dt of one of "
            "the scenes so that every * dt is a whole number of the other's steps."
        )
    return round(every), round(n_steps)
