"""`pdfrac bench --gradient`: time and memory of reverse mode through `observe` against
the forward run, for several run lengths, precisions and adjoints."""

import time

import jax
import jax.numpy as jnp
import numpy as np

# (built-in scene, steps): the small plate at three lengths and the paper's run.
CASES = (("small", 1000), ("small", 5000), ("small", 10000), ("paper_branching", 1800))
# binomial checkpointing (observe(checkpoints=8)) measured 6.3-12x the forward at ~25x the
# state: docs/differentiating.md keeps those figures; the table compares the default and
# the reversible adjoint.


def _variants():
    from .._adjoint import ReversibleAdjoint

    # name -> observe keywords
    return {
        "checkpointed (default)": dict(block=None, checkpoint_steps=True),
        "reversible": dict(adjoint=ReversibleAdjoint()),
    }


def _setup(name, precision):
    import pdfrac_jax as pf

    data = pf.load_scene(name).to_dict()
    data["precision"] = precision
    if precision == "float64":
        jax.config.update("jax_enable_x64", True)
    return pf.Scene.from_dict(data).build()


def _loss_of_scale(setup, n_steps, every, options):
    import pdfrac_jax as pf
    from pdfrac_jax.calibrate import with_factors

    observables = {"K": pf.Energy("kinetic"), "D": pf.DamageIntegral()}

    def loss(scale):
        run = with_factors(setup, {"load": scale})
        out = pf.observe(run, observables, every=every, n_steps=n_steps, **options)
        return jnp.sum(out["K"]) + jnp.sum(out["D"])

    return loss


def _alternated(fns, x, repeats):
    """Each function's median time (s) and the median over rounds of its time over the
    first one's, timed in alternation (A B C A B C ...) after a warm-up call each: on a
    shared machine a ratio within one round is steadier than a ratio of medians."""
    for fn in fns:
        jax.block_until_ready(fn(x))
    times = np.zeros((repeats, len(fns)))
    for i in range(repeats):
        for j, fn in enumerate(fns):
            t0 = time.perf_counter()
            jax.block_until_ready(fn(x))
            times[i, j] = time.perf_counter() - t0
    ratios = np.median(times / times[:, :1], axis=0)
    return np.median(times, axis=0).tolist(), ratios.tolist()


def bench_gradient(
    cases=CASES, variants=None, precisions=("float32", "float64"), repeats: int = 3, out=print
) -> list[dict]:
    """Forward and value-and-gradient (d loss / d load scale) of each case and adjoint,
    timed in alternation (`repeats` rounds; the ratio is the median of the rounds').

    The working memory is XLA's temporary allocation of the compiled program (what the
    gradient needs beyond its inputs and outputs), against the bytes of one state.
    """
    variants = _variants() if variants is None else variants
    rows = []
    out("reverse mode through observe (loss: sum of K and the damage integral at every")
    out("10th step; gradient with respect to the load amplitude), medians, the forward run")
    out(f"and each gradient timed in alternation ({repeats} rounds):")
    for precision in precisions:
        for name, n_steps in cases:
            setup = _setup(name, precision)  # observe runs n_steps, whatever the scene's end
            state_bytes = sum(x.nbytes for x in jax.tree_util.tree_leaves(setup.state))
            scale = jnp.asarray(1.0, setup.state.u.dtype)
            # Compiled once each: the memory analysis and the timed calls read the same
            # executable (a jit call after `lower().compile()` compiled it again).
            fns = [jax.jit(_loss_of_scale(setup, n_steps, 10, {})).lower(scale).compile()]
            temps = []
            for options in variants.values():
                grad = jax.jit(jax.value_and_grad(_loss_of_scale(setup, n_steps, 10, options)))
                grad = grad.lower(scale).compile()
                temps.append(getattr(grad.memory_analysis(), "temp_size_in_bytes", float("nan")))
                fns.append(grad)
            seconds, ratios = _alternated(fns, scale, repeats)
            mib = state_bytes / 2**20
            out(
                f"  {name} {n_steps} steps {precision}: forward {seconds[0]:.2f} s "
                f"(state {mib:.1f} MiB)"
            )
            for j, (variant, temp) in enumerate(zip(variants, temps, strict=True), start=1):
                row = dict(case=name, steps=n_steps, precision=precision, variant=variant)
                row.update(forward_s=seconds[0], grad_s=seconds[j], ratio=ratios[j])
                row.update(temp_bytes=temp, state_bytes=state_bytes)
                rows.append(row)
                out(
                    f"    {variant:22s} value+grad {seconds[j]:6.2f} s ({ratios[j]:4.1f}x "
                    f"the forward), working memory {temp / 2**20:7.1f} MiB "
                    f"({temp / state_bytes:5.1f}x the state)"
                )
    return rows
