"""`jit` for the solver's programs: asynchronous dispatch, and cheaper compilation where it pays."""

import functools

import equinox as eqx
import jax

# Programs that run a few hundred times per run at most (frames, energy checks, the
# initial state, the stability limit) spend more time compiling than running. On CPU,
# XLA's older loop emitters at LLVM -O1 compile them in about half the time and, for
# these reductions over bond arrays, also run them faster (paper grid, float32: a full
# frame 1.32 -> 0.52 s to compile, 7.8 -> 3.4 ms to run; same values bit for bit).
# The time step keeps XLA's defaults: its fused loops run 1.5x slower the light way.
_LIGHT_OPTIONS = {
    "cpu": {"xla_cpu_use_fusion_emitters": False, "xla_backend_optimization_level": 1},
}


try:  # JAX's test that no transformation is running (private; without it, tracers tell)
    from jax._src.core import trace_state_clean as _trace_state_clean
except ImportError:  # pragma: no cover

    def _trace_state_clean() -> bool:
        return True


def _outside_transformations(dynamic) -> bool:
    """No jit, grad or vmap is tracing this call (not even with constant arguments)."""
    tracers = any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(dynamic))
    return not tracers and _trace_state_clean()


def dispatch_jit(fun=None, *, light: bool = False):
    """`eqx.filter_jit` without the wait: returns as soon as the work is queued.

    eqx.filter_jit blocks on every call until the result is ready (it waits on a
    marker output to surface `eqx.error_if` messages). The runner instead queues the
    next chunk before it writes the last frame, so host work overlaps the computation.
    Array leaves of the arguments are traced; everything else is static.
    light=True compiles with the backend's cheap options (see _LIGHT_OPTIONS), for
    programs that run rarely; results are the same.
    """
    if fun is None:
        return functools.partial(dispatch_jit, light=light)
    programs = {}

    def program(dynamic):
        # Compiler options are for top-level programs only: under jit, grad or vmap the
        # call is inlined into the caller's program, so it takes the plain variant.
        top_level = _outside_transformations(dynamic)
        backend = jax.default_backend() if top_level else None
        if backend not in programs:
            options = _LIGHT_OPTIONS.get(backend) if light and top_level else None

            def run(static, dynamic):
                args, kwargs = eqx.combine(dynamic, static)
                return fun(*args, **dict(kwargs))

            programs[backend] = jax.jit(run, static_argnums=0, compiler_options=options)
        return programs[backend]

    @functools.wraps(fun)
    def call(*args, **kwargs):
        # Keyword arguments as sorted pairs: the static half must be hashable.
        dynamic, static = eqx.partition((args, tuple(sorted(kwargs.items()))), eqx.is_array)
        return program(dynamic)(static, dynamic)

    return call
