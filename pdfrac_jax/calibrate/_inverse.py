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

import equinox as eqx
import h5py
import jax
import jax.numpy as jnp
import numpy as np
import optax

from .._adjoint import ReversibleAdjoint
from .._errors import SceneError
from .._observe import CrackExtent, DamageIntegral, Energy, Probe, observe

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


def _adjoint_for(setup):
    """The reversible adjoint (about 2.5 forward runs a gradient, flat memory) where the
    scene's law allows it, else observe's default."""
    law = setup.simulation.model.degradation
    return ReversibleAdjoint() if law.irreversible is None else None


def _prediction(log_factors, setup, observables, every, n_steps, adjoint=None):
    factors = {k: jnp.exp(v) for k, v in log_factors.items()}
    run = with_factors(setup, factors)
    return observe(run, observables, every=every, n_steps=n_steps, adjoint=adjoint)


def _residuals(log_factors, setup, observables, target, scale, every, n_steps, adjoint=None):
    """The misfits, weighted so that their sum of squares is the loss: each series over
    the square root of its length times its mean square."""
    pred = _prediction(log_factors, setup, observables, every, n_steps, adjoint)
    return jnp.concatenate(
        [jnp.ravel(pred[k] - target[k]) / jnp.sqrt(target[k].size * scale[k]) for k in target]
    )


def _loss_value(log_factors, setup, observables, target, scale, every, n_steps, adjoint=None):
    residuals = _residuals(log_factors, setup, observables, target, scale, every, n_steps, adjoint)
    return jnp.sum(residuals**2)


@eqx.filter_jit
def _jacobian(theta, setup, observables, target, scale, every, n_steps):
    """(residuals, d residuals / d log-factors) by forward mode (one jvp per parameter)."""

    def residuals(th):
        return _residuals(th, setup, observables, target, scale, every, n_steps)

    return residuals(theta), jax.jacfwd(residuals)(theta)


def gauss_newton(residuals, jacobian, names):
    """The Gauss-Newton approximation at an optimum, from the weighted residuals r [N] and
    their Jacobian J [N, p] with respect to the log-factors.

    Returns:
        A dict: sigma2 = |r|^2 / (N - p) (the misfit's variance in the loss's units),
        covariance of the log-factors sigma2 (J^T J)^-1 [p, p], std of the factors
        (exp(theta) times that of theta: relative errors), correlation [p, p], the
        eigenvalues of J^T J (ascending) and their eigenvectors (columns: the weakest
        direction first, the valley along which a fit is least determined) and their
        condition number.
    """
    r, J = np.asarray(residuals, np.float64), np.asarray(jacobian, np.float64)
    n, p = J.shape
    normal = J.T @ J
    sigma2 = float(r @ r) / max(n - p, 1)
    covariance = sigma2 * np.linalg.pinv(normal)
    std = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    correlation = covariance / np.maximum(np.outer(std, std), np.finfo(float).tiny)
    eigenvalues, eigenvectors = np.linalg.eigh(normal)
    return dict(
        names=list(names),
        sigma2=sigma2,
        covariance=covariance,
        std=std,
        correlation=correlation,
        eigenvalues=eigenvalues,
        eigenvectors=eigenvectors,
        condition=float(eigenvalues[-1] / eigenvalues[0]) if eigenvalues[0] > 0 else np.inf,
    )


@functools.lru_cache
def _optimizer(learning_rate):
    return optax.adam(learning_rate) if learning_rate else optax.lbfgs()


@eqx.filter_jit
def _fit_step(
    theta, opt_state, optimizer, setup, observables, target, scale, every, n_steps, adjoint
):
    """One optimizer step, compiled once for every fit of the same Setup structure: the
    L-BFGS line search traces the loss inside its loop, so an uncompiled update compiled
    the whole run anew at every iteration (20 s each, and the JIT ran out of code memory
    after ~45 iterations)."""

    def loss(th):
        return _loss_value(th, setup, observables, target, scale, every, n_steps, adjoint)

    value, grad = jax.value_and_grad(loss)(theta)
    updates, opt_state = optimizer.update(
        grad, opt_state, theta, value=value, grad=grad, value_fn=loss
    )
    return optax.apply_updates(theta, updates), opt_state, value


def run_inverse(
    setup,
    record: str,
    parameters: dict,
    *,
    steps=60,
    learning_rate=None,
    gauss_newton_steps=4,
    covariance: bool = True,
    out=None,
):
    """Fit `parameters` ({name: start factor}) of `setup` to `record` on the log-factors
    by optax's L-BFGS with a zoom line search (or Adam with `learning_rate`), then
    `gauss_newton_steps` Levenberg-Marquardt steps (J by forward mode); the loss is the
    sum over observables of the mean squared misfit over the record's mean square.
    Gradients through the reversible adjoint where the law allows it.

    Returns:
        A dict: factors, loss history, iterations, wall_s, and gauss_newton (see
        `gauss_newton`: the covariance at the optimum, its spread and its valley; None
        with covariance=False and no Gauss-Newton steps).

    Adam (lr 0.04, 80 iterations) stalled in the valley where load and stiffness trade
    off (loss 3e-3, factors 9-38% off); L-BFGS follows it, and stopped ten times above
    the noise floor from one noise seed in three: the Gauss-Newton steps finish it."""
    for name in parameters:
        if name not in PARAMETERS:
            raise SceneError(f"inverse.parameters: {name!r} is not one of {PARAMETERS}.")
    observed, every, n_steps, points = read_record(record)
    observables = _observables(list(observed), setup.simulation.lattice, points)
    dtype = setup.state.u.dtype
    target = {k: jnp.asarray(v, dtype) for k, v in observed.items()}
    scale = {k: jnp.mean(v**2) for k, v in target.items()}

    theta = {k: jnp.log(jnp.asarray(v, dtype)) for k, v in parameters.items()}
    adjoint = _adjoint_for(setup)
    optimizer = _optimizer(learning_rate)
    opt_state = optimizer.init(theta)
    history, start = [], time.perf_counter()
    for i in range(steps):
        shown = ", ".join(f"{k} {float(jnp.exp(v)):.5f}" for k, v in theta.items())
        # optax's L-BFGS mixes int32 and int64 counters in 64-bit mode, which strict
        # dtype promotion (the tests' setting) refuses.
        with jax.numpy_dtype_promotion("standard"):
            theta, opt_state, value = _fit_step(
                theta,
                opt_state,
                optimizer,
                setup,
                observables,
                target,
                scale,
                every,
                n_steps,
                adjoint,
            )
        history.append(float(value))
        if out is not None and (i % 5 == 0 or i == steps - 1):
            out(f"  iteration {i:3d}: loss {float(value):.3e}; factors {shown}")
    names = sorted(theta)
    vector = jnp.stack([theta[k] for k in names])
    if not (covariance or gauss_newton_steps):
        return dict(
            factors={k: float(jnp.exp(theta[k])) for k in names},
            loss=history,
            iterations=steps,
            wall_s=time.perf_counter() - start,
            gauss_newton=None,
        )

    def jacobian_at(v):
        return _jacobian(
            dict(zip(names, v, strict=True)), setup, observables, target, scale, every, n_steps
        )

    residuals, jac = jacobian_at(vector)
    jac = jnp.stack([jac[k] for k in names], axis=-1)
    damping = 1e-3
    for _ in range(gauss_newton_steps):  # Levenberg-Marquardt on the log-factors
        normal = jac.T @ jac
        step = jnp.linalg.solve(normal + damping * jnp.diag(jnp.diag(normal)), jac.T @ residuals)
        trial_residuals, trial_jac = jacobian_at(vector - step)
        if float(jnp.sum(trial_residuals**2)) < float(jnp.sum(residuals**2)):
            vector, residuals, damping = vector - step, trial_residuals, damping / 10
            jac = jnp.stack([trial_jac[k] for k in names], axis=-1)
            history.append(float(jnp.sum(residuals**2)))
        else:
            damping *= 10
    if out is not None and gauss_newton_steps:
        out(f"  after {gauss_newton_steps} Gauss-Newton steps: loss {history[-1]:.3e}")
    return dict(
        factors={k: float(jnp.exp(v)) for k, v in zip(names, vector, strict=True)},
        loss=history,
        iterations=steps,
        wall_s=time.perf_counter() - start,
        gauss_newton=gauss_newton(residuals, jac, names) | {"factors": np.exp(vector)},
    )
