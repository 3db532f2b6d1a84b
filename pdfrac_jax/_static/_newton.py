"""Newton-Krylov for F(y, args) = 0 with a symmetric positive definite Jacobian, and its
gradient by the implicit function theorem.

Each Newton step linearises F once (`jax.linearize`: the Jacobian-vector product is then
one tangent pass without the primal) and solves J d = -F by conjugate gradients to a
fraction of |F| (inexact Newton). Tolerances are on Euclidean norms. The reverse pass
solves J lambda = y_bar (J is symmetric) by the same conjugate gradients and pulls
-lambda back through F's dependence on args: nothing of the Newton iterations is kept.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax

# the conjugate gradients' tolerance, a fraction of the right-hand side's norm
KRYLOV_RTOL = {jnp.dtype(jnp.float32): 1e-2, jnp.dtype(jnp.float64): 1e-3}


def norm(x):
    """The Euclidean norm of an array."""
    return jnp.sqrt(jnp.sum(x * x))


def conjugate_gradients(apply, b, rtol, max_steps):
    """x with |apply(x) - b| <= rtol |b| (or after max_steps), from x = 0; (x, steps)."""
    target = rtol * norm(b)

    def cond(carry):
        _, _, _, rr, k, going = carry
        return going & (jnp.sqrt(rr) > target) & (k < max_steps)

    def body(carry):
        x, r, p, rr, k, _ = carry
        Ap = apply(p)
        pAp = jnp.sum(p * Ap)
        # Breakdown (p A p at the rounding floor, or a direction of non-positive
        # curvature): keep the last iterate.
        going = pAp > 0
        alpha = jnp.where(going, rr / jnp.where(going, pAp, 1.0), 0.0)
        x = x + alpha * p
        r = r - alpha * Ap
        rr_new = jnp.sum(r * r)
        p = r + jnp.where(going, rr_new / jnp.where(rr > 0, rr, 1.0), 0.0) * p
        return x, r, p, jnp.where(going, rr_new, rr), k + 1, going

    zero = jnp.zeros_like(b)
    start = (zero, b, b, jnp.sum(b * b), jnp.zeros((), jnp.int32), jnp.asarray(True))
    x, _, _, _, k, _ = lax.while_loop(cond, body, start)
    return x, k


def _solve(F, y0, args, rtol, max_steps, krylov_steps):
    """(y, Newton steps, converged): Newton from y0 until |F| <= rtol max(|F(y0)|,
    |y0|) (F is scaled to y's units: its attainable floor is y's rounding)."""
    krylov_rtol = KRYLOV_RTOL[jnp.dtype(y0.dtype)]
    first = norm(F(y0, args))
    target = rtol * jnp.maximum(first, norm(y0))

    def cond(carry):
        _, size, k = carry
        return (size > target) & (k < max_steps)

    def body(carry):
        y, _, k = carry
        value, tangent = jax.linearize(lambda z: F(z, args), y)
        step, _ = conjugate_gradients(tangent, -value, krylov_rtol, krylov_steps)
        y = y + step
        return y, norm(F(y, args)), k + 1

    y, size, k = lax.while_loop(cond, body, (y0, first, jnp.zeros((), jnp.int32)))
    return y, k, size <= target


@eqx.filter_custom_vjp
def _root(args, F, y0, rtol, max_steps, krylov_steps):
    return _solve(F, y0, args, rtol, max_steps, krylov_steps)


@_root.def_fwd
def _root_fwd(perturbed, args, F, y0, rtol, max_steps, krylov_steps):
    out = _solve(F, y0, args, rtol, max_steps, krylov_steps)
    return out, out[0]


@_root.def_bwd
def _root_bwd(y, cotangent, perturbed, args, F, y0, rtol, max_steps, krylov_steps):
    y_bar = cotangent[0]
    if y_bar is None:
        return jax.tree.map(lambda _: None, args)
    _, tangent = jax.linearize(lambda z: F(z, args), y)
    lam, _ = conjugate_gradients(tangent, y_bar, KRYLOV_RTOL[jnp.dtype(y.dtype)] ** 3, krylov_steps)
    _, pull = eqx.filter_vjp(lambda a: F(y, a), args)
    return pull(-lam)[0]


def newton_krylov(F, y0, args, rtol, max_steps, krylov_steps):
    """(y, Newton steps, converged) for F(y, args) = 0, reverse-mode differentiable in
    args by the implicit function theorem (y0 gets no gradient)."""
    return _root(args, F, lax.stop_gradient(y0), rtol, max_steps, krylov_steps)


def stiffness_scale(sim):
    """rho omega_max^2 (N/m^4 in 2D): the lattice's largest stiffness, by which the
    static solvers scale the force density to metres."""
    from .._stability import max_frequency

    omega = max_frequency(sim.model, sim.lattice)
    return lax.stop_gradient(sim.model.density * omega**2).astype(sim.lattice.spacing.dtype)
