"""Inverse calibration: fit a scene's bond energy C, its beta and its load amplitude to an
observed record (HDF5, see `_record`) by gradients through the dynamics (`observe`) and
optax.

Parameters are factors on the scene's values, fitted as logarithms: "bond_energy"
scales C at a fixed stiffness g''(0) = 2 C beta (so it scales Gc and r_c^2), "beta"
scales beta at a fixed C, "load" scales every load field.
"""

import functools
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from .._adjoint import ReversibleAdjoint
from .._errors import SceneError
from .._observe import observe
from ._gauss_newton import gauss_newton, levenberg_marquardt
from ._record import observables_for, observation_steps, read_record

PARAMETERS = ("bond_energy", "beta", "load")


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


def _adjoint_for(setup):
    """The reversible adjoint (about 2.5 forward runs a gradient, flat memory) where the
    scene's law allows it, else observe's default."""
    model = setup.simulation.model
    reversible = model.degradation.irreversible is None and model.contact is None
    return ReversibleAdjoint() if reversible else None


class Misfit(eqx.Module):
    """What a fit compares: the observables, the record's target series, and the steps
    that observe the record's times."""

    observables: dict
    target: dict
    every: int = eqx.field(static=True)
    n_steps: int = eqx.field(static=True)

    @property
    def scale(self) -> dict:
        """Each target series' mean square (what its misfit is weighted by)."""
        return {k: jnp.mean(v**2) for k, v in self.target.items()}

    def residuals(self, log_factors, setup, adjoint=None):
        """The misfits, weighted so that their sum of squares is the loss: each series
        over the square root of its length times its mean square."""
        dtype = setup.state.u.dtype  # the optimizer's factors may be wider than the run
        run = with_factors(
            setup, {k: jnp.exp(jnp.asarray(v, dtype)) for k, v in log_factors.items()}
        )
        pred = observe(
            run, self.observables, every=self.every, n_steps=self.n_steps, adjoint=adjoint
        )
        scale = self.scale
        return jnp.concatenate(
            [
                jnp.ravel(pred[k] - self.target[k]) / jnp.sqrt(self.target[k].size * scale[k])
                for k in self.target
            ]
        )

    def loss(self, log_factors, setup, adjoint=None):
        return jnp.sum(self.residuals(log_factors, setup, adjoint) ** 2)

    def window(self, n_steps: int) -> "Misfit":
        """The misfit of the record's first `n_steps` steps (of the fitting scene), each
        series weighted by its own mean square over that window."""
        if not (0 < n_steps < self.n_steps and n_steps % self.every == 0):
            example = max(self.every, self.n_steps // 2 // self.every * self.every)
            raise SceneError(
                f"inverse.windows: {n_steps!r} steps must be a multiple of the fit's "
                f"observation interval, {self.every} steps, below the record's "
                f"{self.n_steps}; e.g. {example}."
            )
        target = {k: v[: n_steps // self.every + 1] for k, v in self.target.items()}
        return Misfit(self.observables, target, self.every, n_steps)


def misfit_for(setup, record: str) -> Misfit:
    """The Misfit of `setup` against the record file `record`."""
    rec = read_record(record)
    every, n_steps = observation_steps(rec, float(setup.simulation.dt))
    dtype = setup.state.u.dtype
    target = {k: jnp.asarray(v, dtype) for k, v in rec.observations.items()}
    return Misfit(
        observables_for(list(target), setup.simulation.lattice, rec.probe_points),
        target,
        every,
        n_steps,
    )


def _residuals_of(vector, names, setup, misfit):
    return misfit.residuals(dict(zip(names, vector, strict=True)), setup)


_residuals_at = eqx.filter_jit(_residuals_of)


@eqx.filter_jit
def _jacobian(vector, names, setup, misfit):
    """(residuals, d residuals / d log-factors [N, p]) by forward mode (a jvp a parameter)."""

    def residuals(v):
        return _residuals_of(v, names, setup, misfit)

    return residuals(vector), jax.jacfwd(residuals)(vector)


def _levenberg_marquardt(vector, names, setup, misfit, steps, out):
    """`levenberg_marquardt` on `misfit`: Jacobians by forward mode, trials by forward runs."""
    names = tuple(names)
    return levenberg_marquardt(
        vector,
        lambda v: _jacobian(v, names, setup, misfit),
        lambda v: _residuals_at(v, names, setup, misfit),
        steps,
        out,
    )


@eqx.filter_jit
def _loss_at(log_factors, setup, misfit):
    return misfit.loss(log_factors, setup)


@functools.lru_cache
def _optimizer(learning_rate):
    return optax.adam(learning_rate) if learning_rate else optax.lbfgs()


@eqx.filter_jit
def _fit_step(theta, opt_state, optimizer, setup, misfit, adjoint):
    """One optimizer step, compiled once for every fit of the same Setup structure: the
    L-BFGS line search traces the loss inside its loop, so an uncompiled update compiled
    the whole run anew at every iteration (20 s each, and the JIT ran out of code memory
    after ~45 iterations). L-BFGS takes the value and gradient its line search left in
    its state (one gradient an iteration instead of two)."""

    def loss(th):  # in the factors' dtype (L-BFGS's state), whatever the run's
        return misfit.loss(th, setup, adjoint).astype(jnp.result_type(float))

    if _stores_gradient(opt_state):
        value, grad = optax.value_and_grad_from_state(loss)(theta, state=opt_state)
    else:
        value, grad = jax.value_and_grad(loss)(theta)
    updates, opt_state = optimizer.update(
        grad, opt_state, theta, value=value, grad=grad, value_fn=loss
    )
    return optax.apply_updates(theta, updates), opt_state, value


def _strongly_typed(tree):
    """tree with its weakly typed arrays made strong: L-BFGS's init holds weak scalars that
    its update returns strong, and `_fit_step` compiled twice (15 s each on the small plate)."""
    return jax.tree.map(lambda x: jnp.asarray(x, x.dtype) if isinstance(x, jax.Array) else x, tree)


def _stores_gradient(opt_state) -> bool:
    return optax.tree.get(opt_state, "grad", default=None) is not None


def _iterate(theta, opt_state, optimizer, setup, misfit, adjoint, steps, history, out, first):
    for i in range(first, first + steps):
        shown = ", ".join(f"{k} {float(jnp.exp(v)):.5f}" for k, v in theta.items())
        # optax's L-BFGS mixes int32 and int64 counters in 64-bit mode, which strict
        # dtype promotion (the tests' setting) refuses.
        try:
            with jax.numpy_dtype_promotion("standard"):
                theta, opt_state, value = _fit_step(
                    theta, opt_state, optimizer, setup, misfit, adjoint
                )
        except eqx.EquinoxRuntimeError as exc:
            # a line-search trial far from the record (displacements past the reversible
            # adjoint's range): this start stops where it was, the others go on
            if out is not None:
                why = [line for line in str(exc).splitlines() if "pdfrac_jax: " in line]
                out(f"  iteration {i:3d} stopped: {(why or [str(exc)])[0][:160]}")
            history.append(np.inf)
            return theta, opt_state
        history.append(float(value))
        if out is not None and (i % 5 == 0 or i == first + steps - 1):
            out(f"  iteration {i:3d}: loss {float(value):.3e}; factors {shown}")
    return theta, opt_state


def run_inverse(
    setup,
    record: str,
    parameters: dict,
    *,
    steps=60,
    learning_rate=None,
    gauss_newton_steps=4,
    covariance: bool = True,
    starts=(),
    start_steps=10,
    windows=(),
    window_steps=4,
    out=None,
):
    """Fit `parameters` ({name: start factor}) of `setup` to `record` on the log-factors
    by optax's L-BFGS with a zoom line search (or Adam with `learning_rate`), then
    `gauss_newton_steps` Levenberg-Marquardt steps (J by forward mode); the loss is the
    sum over observables of the mean squared misfit over the record's mean square.
    Gradients through the reversible adjoint where the law allows it. With `starts`
    (more start factor dicts, same names), a multi-start: `start_steps` iterations from
    each start (`parameters` first), then the lowest loss goes on to `steps` in all.
    With `windows` (increasing step counts of the fitting scene), a continuation in time
    before the Levenberg-Marquardt steps on the whole record: `window_steps` of them on
    the record's first `windows[0]` steps, then on the first `windows[1]`, ... A short
    window is cheaper and less nonlinear: the signals have not yet drifted a wave period
    apart (on the seed's plate from 20% off the whole record's Gauss-Newton steps crept
    along the C-load valley; a 700-step window reached the truth in four).

    Returns:
        A dict: factors, loss history (of the start kept), iterations, wall_s,
        start_losses (each start's loss after its first iterations; one entry without
        `starts`), start_index (the start kept), and gauss_newton (see `gauss_newton`:
        the covariance at the optimum, its spread and its valley; None with
        covariance=False and no Gauss-Newton steps).

    Adam (lr 0.04, 80 iterations) stalled in the valley where load and stiffness trade
    off (loss 3e-3, factors 9-38% off); L-BFGS follows it (with a multi-start, to the
    noise floor from every seed of `inverse_noisy`). A start whose beta puts the
    stability limit below dt is refused: the run would grow without bound."""
    dt = float(setup.simulation.dt)
    for number, start in enumerate((parameters, *starts)):
        key = "inverse.start" if number == 0 else f"inverse.starts[{number - 1}]"
        for name in start:
            if name not in PARAMETERS:
                raise SceneError(f"inverse.parameters: {name!r} is not one of {PARAMETERS}.")
        # beta scales the stiffness g''(0) = 2 C beta, so the limit as 1 / sqrt(beta)
        if start.get("beta", 1.0) > (setup.dt_limit / dt) ** 2:
            raise SceneError(
                f"{key}.beta = {start['beta']!r} puts the stability limit below the scene's "
                f"dt = {dt:.4g} s ({setup.dt_limit / start['beta'] ** 0.5:.4g} s); start "
                f"below {(setup.dt_limit / dt) ** 2:.4g}, or set a smaller dt in "
                '[inverse.overrides] ("time.dt").'
            )
        if sorted(start) != sorted(parameters):
            raise SceneError(
                f"inverse.starts: {sorted(start)} must name the same parameters as the "
                f"start, {sorted(parameters)}."
            )
    misfit = misfit_for(setup, record)
    if list(windows) != sorted(set(windows)):
        raise SceneError(f"inverse.windows = {list(windows)} must increase, e.g. [600, 1200].")
    shorter = [misfit.window(n) for n in windows]  # checked before any compile
    dtype = jnp.result_type(float)  # L-BFGS in float64 where JAX has it, for any run
    adjoint = _adjoint_for(setup)
    optimizer = _optimizer(learning_rate)
    wall = time.perf_counter()
    probe = min(start_steps, steps) if starts else steps
    tried = []
    for number, start in enumerate((parameters, *starts)):
        if starts and out is not None:
            out(f"  start {number}: {dict(start)}")
        theta = {k: jnp.log(jnp.asarray(v, dtype)) for k, v in start.items()}
        history = []
        opt_state = _strongly_typed(optimizer.init(theta))
        theta, opt_state = _iterate(
            theta, opt_state, optimizer, setup, misfit, adjoint, probe, history, out, 0
        )
        if not starts:
            loss = (history or [np.nan])[-1]
        elif not np.isfinite(history[-1]):
            loss = np.inf
        else:  # L-BFGS's line search left the loss at theta in its state; Adam does not
            stored = optax.tree.get(opt_state, "value", default=None)
            loss = float(_loss_at(theta, setup, misfit) if stored is None else stored)
        tried.append((loss, theta, opt_state, history))
    start_losses = [t[0] for t in tried]
    kept = int(np.argmin(start_losses))
    _, theta, opt_state, history = tried[kept]
    theta, opt_state = _iterate(
        theta, opt_state, optimizer, setup, misfit, adjoint, steps - probe, history, out, probe
    )
    names = sorted(theta)
    vector = jnp.stack([theta[k] for k in names])
    result = dict(iterations=steps, start_losses=start_losses, start_index=kept, gauss_newton=None)
    for part in shorter:
        vector, _, _, losses = _levenberg_marquardt(vector, names, setup, part, window_steps, out)
        result.setdefault("windows", []).append(
            dict(n_steps=part.n_steps, loss=losses, factors=jnp.exp(vector))
        )
        if out is not None:
            out(f"  window of {part.n_steps} steps: loss {losses[0]:.3e} -> {losses[-1]:.3e}")
    if covariance or gauss_newton_steps:
        vector, residuals, jac, losses = _levenberg_marquardt(
            vector, names, setup, misfit, gauss_newton_steps, out
        )
        history.extend(losses if not history else losses[1:])
        if out is not None and gauss_newton_steps:
            out(f"  after {gauss_newton_steps} Gauss-Newton steps: loss {history[-1]:.3e}")
        result["gauss_newton"] = gauss_newton(residuals, jac, names) | {"factors": jnp.exp(vector)}
    return result | dict(
        factors={k: float(jnp.exp(v)) for k, v in zip(names, vector, strict=True)},
        loss=history,
        wall_s=time.perf_counter() - wall,
    )
