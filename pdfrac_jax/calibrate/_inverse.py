"""Inverse calibration: fit a scene's bond energy C, its beta and its load amplitude to an
observed record (HDF5) by gradients through the dynamics (`observe`) and optax.

A record holds `/observations/<name>` [n_obs, ...] for some of the observables below,
with attributes `every` and `n_steps` (steps between observations, steps run) and the
probe points `/observations/probe_points` [n, 2] (m). `write_record` makes one from a
scene (a synthetic record, optionally with noise); `run_inverse` fits a job.

Parameters are factors on the scene's values, fitted as logarithms: "bond_energy"
scales C at a fixed stiffness g''(0) = 2 C beta (so it scales Gc and r_c^2), "beta"
scales beta at a fixed C, "load" scales every load field.
"""

import functools
import time
from typing import Any

import equinox as eqx
import h5py
import jax
import jax.numpy as jnp
import numpy as np
import optax

from .._errors import SceneError
from .._observe import CrackExtent, DamageIntegral, Energy, Probe, observe
from ..scene import Spec
from ..scene._schema import check_choice
from ..scene._specs import require

PARAMETERS = ("bond_energy", "beta", "load")
OBSERVABLES = ("probe_u", "kinetic", "elastic", "damage_integral", "crack_extent")


def with_factors(setup, factors: dict):
    """The Setup with its C, beta and load fields multiplied by `factors` (traceable)."""
    sim = setup.simulation
    pot = sim.model.potential
    C, beta = pot.C, pot.beta
    if "bond_energy" in factors:
        C, beta = C * factors["bond_energy"], beta / factors["bond_energy"]
    if "beta" in factors:
        beta = beta * factors["beta"]
    sim = eqx.tree_at(lambda s: (s.model.potential.C, s.model.potential.beta), sim, (C, beta))
    if "load" in factors:
        sim = eqx.tree_at(
            lambda s: [load.field for load in s.loads],
            sim,
            [load.field * factors["load"] for load in sim.loads],
        )
    return eqx.tree_at(lambda s: s.simulation, setup, sim)


def _observables(names, lattice, probe_points):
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
        _observables(names, setup.simulation.lattice, probe_points),
        every=every,
        n_steps=n_steps,
    )
    rng = np.random.default_rng(seed)
    with h5py.File(path, "w") as f:
        group = f.create_group("observations")
        group.attrs["every"] = every
        group.attrs["n_steps"] = n_steps
        group.create_dataset("probe_points", data=np.asarray(probe_points, dtype=np.float64))
        for name, value in obs.items():
            value = np.asarray(value, dtype=np.float64)
            rms = np.sqrt(np.mean(value**2))
            group.create_dataset(name, data=value + noise * rms * rng.standard_normal(value.shape))
    return obs


def read_record(path):
    """(observations {name: array}, every, n_steps, probe points) of a record."""
    try:
        with h5py.File(path, "r") as f:
            group = f["observations"]
            names = [k for k in group if k != "probe_points"]
            data = {k: group[k][()] for k in names}
            return (
                data,
                int(group.attrs["every"]),
                int(group.attrs["n_steps"]),
                group["probe_points"][()],
            )
    except (OSError, KeyError) as exc:
        raise SceneError(
            f"record {path!r} cannot be read as an observation record: {exc}"
        ) from None


def _loss_value(log_factors, setup, observables, target, scale, every, n_steps):
    factors = {k: jnp.exp(v) for k, v in log_factors.items()}
    pred = observe(with_factors(setup, factors), observables, every=every, n_steps=n_steps)
    return sum(jnp.mean((pred[k] - target[k]) ** 2) / scale[k] for k in target)


@functools.lru_cache
def _optimizer(learning_rate):
    return optax.adam(learning_rate) if learning_rate else optax.lbfgs()


@eqx.filter_jit
def _fit_step(theta, opt_state, optimizer, setup, observables, target, scale, every, n_steps):
    """One optimizer step, compiled once for every fit of the same Setup structure: the
    L-BFGS line search traces the loss inside its loop, so an uncompiled update compiled
    the whole run anew at every iteration (20 s each, and the JIT ran out of code memory
    after ~45 iterations)."""

    def loss(th):
        return _loss_value(th, setup, observables, target, scale, every, n_steps)

    value, grad = jax.value_and_grad(loss)(theta)
    updates, opt_state = optimizer.update(
        grad, opt_state, theta, value=value, grad=grad, value_fn=loss
    )
    return optax.apply_updates(theta, updates), opt_state, value


def run_inverse(setup, record: str, parameters: dict, *, steps=60, learning_rate=None, out=None):
    """Fit `parameters` ({name: start factor}) of `setup` to `record` on the log-factors
    by optax's L-BFGS with a zoom line search (or Adam with `learning_rate`); the loss is
    the sum over observables of the mean squared misfit over the record's mean square.
    Returns a dict: factors, loss history, iterations, wall_s.

    Adam (lr 0.04, 80 iterations) stalled in the valley where load and stiffness trade
    off (loss 3e-3, factors 9-38% off); L-BFGS follows it."""
    for name in parameters:
        if name not in PARAMETERS:
            raise SceneError(f"inverse.parameters: {name!r} is not one of {PARAMETERS}.")
    observed, every, n_steps, points = read_record(record)
    observables = _observables(list(observed), setup.simulation.lattice, points)
    dtype = setup.state.u.dtype
    target = {k: jnp.asarray(v, dtype) for k, v in observed.items()}
    scale = {k: jnp.mean(v**2) for k, v in target.items()}

    theta = {k: jnp.log(jnp.asarray(v, dtype)) for k, v in parameters.items()}
    optimizer = _optimizer(learning_rate)
    opt_state = optimizer.init(theta)
    history, start = [], time.perf_counter()
    for i in range(steps):
        shown = ", ".join(f"{k} {float(jnp.exp(v)):.5f}" for k, v in theta.items())
        # optax's L-BFGS mixes int32 and int64 counters in 64-bit mode, which strict
        # dtype promotion (the tests' setting) refuses.
        with jax.numpy_dtype_promotion("standard"):
            theta, opt_state, value = _fit_step(
                theta, opt_state, optimizer, setup, observables, target, scale, every, n_steps
            )
        history.append(float(value))
        if out is not None and (i % 5 == 0 or i == steps - 1):
            out(f"  iteration {i:3d}: loss {float(value):.3e}; factors {shown}")
    return dict(
        factors={k: float(jnp.exp(v)) for k, v in theta.items()},
        loss=history,
        iterations=steps,
        wall_s=time.perf_counter() - start,
    )


# ---- the job file (`pdfrac calibrate JOB.toml` with an [inverse] table) ----------------
class SyntheticSpec(Spec):
    """Make the record from the job's scene first (its own parameters are the truth)."""

    section = "inverse.synthetic"
    observables: tuple[str, ...]
    every: int
    n_steps: int
    probe_points: tuple[tuple[float, ...], ...] = ()
    noise: float = 0.0
    seeds: tuple[int, ...] = (0,)

    def validate(self):
        for name in self.observables:
            check_choice("inverse.synthetic.observables[]", name, OBSERVABLES)
        require(
            self.every >= 1 and self.n_steps >= self.every,
            "inverse.synthetic: need 1 <= every <= n_steps.",
        )
        require(
            0 <= self.noise < 1, f"inverse.synthetic.noise = {self.noise!r} must lie in [0, 1)."
        )
        require(bool(self.seeds), "inverse.synthetic.seeds: give at least one seed.")


class InverseSpec(Spec):
    """What to fit (start factors on the scene's values) to which record."""

    section = "inverse"
    scene: str
    record: str
    start: Any  # {parameter: start factor}
    steps: int = 30
    learning_rate: float | None = None  # None: L-BFGS; a number: Adam with it
    synthetic: SyntheticSpec | None = None

    def validate(self):
        for name, value in self.start.items():
            check_choice("inverse.start", name, PARAMETERS)
            require(
                isinstance(value, int | float) and not isinstance(value, bool) and value > 0,
                f"inverse.start.{name} = {value!r} must be a positive factor.",
            )
        require(self.steps >= 1, f"inverse.steps = {self.steps!r} must be >= 1.")


class InverseJob(Spec):
    section = "scene"
    what = "the inverse job"
    inverse: InverseSpec
    title: str = ""


def run_inverse_job(path: str, out=print) -> str:
    """Run an inverse job file; returns its report (also written next to it)."""
    import os
    import tomllib

    from ..scene import load_scene

    with open(path, "rb") as f:
        job = InverseJob.from_dict(tomllib.load(f))
    spec = job.inverse
    here = os.path.dirname(os.path.abspath(path))

    def local(name):
        return name if os.path.isabs(name) else os.path.join(here, name)

    scene_ref = spec.scene if not spec.scene.endswith(".toml") else local(spec.scene)
    setup = load_scene(scene_ref).build()
    lines = [
        f"inverse job: {job.title or path}",
        f"scene: {spec.scene}; start factors {dict(spec.start)}",
    ]
    syn = spec.synthetic
    runs = []
    for seed in syn.seeds if syn else (None,):
        record = local(spec.record)
        if syn:
            if len(syn.seeds) > 1:
                record = record.replace(".h5", f"_seed{seed}.h5")
            write_record(
                record,
                setup,
                syn.observables,
                every=syn.every,
                n_steps=syn.n_steps,
                probe_points=syn.probe_points,
                noise=syn.noise,
                seed=seed,
            )
            out(f"record {record} (synthetic, noise {syn.noise:g}, seed {seed})")
        result = run_inverse(
            setup,
            record,
            dict(spec.start),
            steps=spec.steps,
            learning_rate=spec.learning_rate,
            out=out,
        )
        runs.append(result)
        errors = ", ".join(
            f"{k} {v:.5f} ({100 * (v - 1):+.3f}%)" for k, v in result["factors"].items()
        )
        lines.append(
            f"record {os.path.basename(record)}: {result['iterations']} iterations in "
            f"{result['wall_s']:.1f} s; loss {result['loss'][0]:.3e} -> {result['loss'][-1]:.3e}; "
            f"recovered factors (truth 1 for a synthetic record): {errors}"
        )
    if len(runs) > 1:
        for name in spec.start:
            values = np.asarray([r["factors"][name] for r in runs])
            lines.append(
                f"{name}: mean {values.mean():.5f}, spread (std) {values.std(ddof=1):.5f} "
                f"over {len(runs)} noise seeds"
            )
    lines.append(
        "loss along the way (first run, every 5 iterations): "
        + ", ".join(f"{v:.2e}" for v in runs[0]["loss"][::5])
    )
    report = "\n".join(lines)
    with open(os.path.splitext(path)[0] + "_report.txt", "w") as f:
        f.write(report + "\n")
    return report
