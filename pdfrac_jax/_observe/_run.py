"""A run to observables, differentiable end to end, with reverse mode in bounded memory.

The steps are nested scans, each level under `jax.checkpoint`: blocks of observation
intervals, intervals of `every` steps, and each step itself. Reverse mode then keeps the
state at every block start, at every interval start of the block being differentiated
and at every step of the interval being differentiated, and recomputes the rest:
about (n_obs / block + block + every) states instead of one per step (plus one step's
intermediates), for about three extra forward passes.
"""

import math

import equinox as eqx
import equinox.internal as eqxi
import jax
import jax.numpy as jnp
from jax import lax

from .._adjoint import ReversibleAdjoint, check_reversible, reversible_observe
from .._state import State
from .._stepper import Simulation, fold, step


def observe(
    setup,
    observables: dict,
    *,
    every: int,
    n_steps: int | None = None,
    state: State | None = None,
    block: int | None = None,
    checkpoints: int | None = None,
    checkpoint_steps: bool = True,
    adjoint=None,
) -> dict:
    """Run a Setup and return its observables at steps 0, every, 2 every, ..., n_steps.

    Differentiable with `jax.grad`, `jax.jacfwd` and `jax.vmap` with respect to any array
    of the Setup (load fields, the potential's C and beta, density, influence
    parameters, the initial state): make the Setup a function of the parameters (for
    example with `eqx.tree_at`) and call this inside the function differentiated.

    Arguments:
        setup: the Setup (`Scene.build()` or `Setup.from_simulation`).
        observables: {name: observable} (`Energy`, `Probe`, `DamageIntegral`,
            `CrackExtent`, or any `AbstractObservable`).
        every: steps between observations.
        n_steps: steps to run (default the Setup's, rounded down to a multiple of every).
        state: the start state (default the Setup's).
        block: observation intervals per checkpointed block (default about
            sqrt(n_obs); n_obs: one level only, the fastest reverse mode, memory ~ n_obs
            states).
        checkpoints: instead of blocks, binomial checkpointing of the intervals with this
            many stored states (equinox's treeverse scan, as diffrax's
            RecursiveCheckpointAdjoint): memory ~ checkpoints states, more recomputation.
        checkpoint_steps: also checkpoint each step (memory ~ one state per step of an
            interval instead of all of a step's intermediates; one more forward pass).
        adjoint: None (the checkpointed reverse mode above, forward mode too), or
            `ReversibleAdjoint()`: reverse mode by running the steps backwards, about
            three forward runs of time and a few states of memory for any number of
            steps (block, checkpoints and checkpoint_steps then do not apply).

    Returns:
        {name: array [n_steps // every + 1, ...]} (the value at step 0 first).

    Instant breaking is a step function of the strain: its breaking events have no
    derivative, so a gradient through it sees the elastic response of the bonds that
    are intact at each step and nothing of when they break. The seed's smooth laws
    (`TimeIntegratedDegradation`, `MaxStrainDegradation` with a ramp) are differentiable.
    """
    n_steps = setup.n_steps if n_steps is None else n_steps
    if every < 1:
        raise ValueError(f"observe(every={every}): give a positive number of steps.")
    n_obs = n_steps // every
    if n_obs < 1:
        raise ValueError(f"observe: n_steps = {n_steps} is less than every = {every}.")
    if block is None:
        block = n_obs if n_obs <= 16 else math.isqrt(n_obs - 1) + 1
    block = max(1, min(block, n_obs))
    state = setup.state if state is None else state
    if adjoint is not None:
        if not isinstance(adjoint, ReversibleAdjoint):
            raise TypeError(f"observe(adjoint={adjoint!r}): give None or ReversibleAdjoint().")
        sim = check_reversible(setup.simulation, observables)
        return _observe_reversible((sim, state, observables), adjoint, every, n_obs)
    return _observe(
        setup.simulation, state, observables, every, n_obs, block, checkpoints, checkpoint_steps
    )


_observe_reversible = eqx.filter_jit(reversible_observe)


@eqx.filter_jit
def _observe(
    sim: Simulation, state: State, observables, every, n_obs, block, checkpoints, ckpt_steps
):
    def measure(s):
        return {name: o(sim, s) for name, o in observables.items()}

    one_step = jax.checkpoint(lambda s: step(sim, s)) if ckpt_steps else (lambda s: step(sim, s))

    def run_interval(s, _):
        s, _ = lax.scan(lambda c, _: (one_step(c), None), s, None, length=every)
        s = fold(s)
        return s, measure(s)

    first = jax.tree.map(lambda x: x[None], measure(state))
    if checkpoints is not None:
        _, ys = eqxi.scan(
            run_interval, state, None, length=n_obs, kind="checkpointed", checkpoints=checkpoints
        )
        return jax.tree.map(lambda *xs: jnp.concatenate(xs), first, ys)
    interval = jax.checkpoint(run_interval)

    @jax.checkpoint
    def block_of_intervals(s, _):
        return lax.scan(interval, s, None, length=block)

    n_blocks, rest = divmod(n_obs, block)
    pieces = [first]
    s = state
    if n_blocks:
        s, ys = lax.scan(block_of_intervals, s, None, length=n_blocks)
        pieces.append(jax.tree.map(lambda x: x.reshape((-1,) + x.shape[2:]), ys))
    if rest:
        s, ys = lax.scan(interval, s, None, length=rest)
        pieces.append(ys)
    return jax.tree.map(lambda *xs: jnp.concatenate(xs), *pieces)
