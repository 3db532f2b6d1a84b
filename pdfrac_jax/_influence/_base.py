"""The influence-function interface J(s), s = |xi|/eps in [0, 1]: positive, decreasing, J(1) = 0."""

import abc

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

# Gauss-Legendre nodes on [0, 1]; moments are polynomial-exact to degree 2*64-1 and
# accurate for the smooth families here, and they stay differentiable in J's parameters.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(64)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W


class AbstractInfluence(eqx.Module):
    """J(s) on [0, 1]; zero for s >= 1."""

    @abc.abstractmethod
    def profile(self, s: Float[ArrayLike, "..."]) -> Float[Array, "..."]:
        """J(s) for 0 <= s < 1 (values outside need not be zero)."""

    def __call__(self, s):
        s = jnp.asarray(s)
        return jnp.where(s < 1.0, self.profile(jnp.clip(s, 0.0, 1.0)), 0.0)

    def moment(self, k: int) -> Float[Array, ""]:
        """M_k = int_0^1 s^k J(s) ds, by Gauss-Legendre quadrature."""
        x = jnp.asarray(_GL_X)
        return jnp.sum(jnp.asarray(_GL_W) * x**k * self.profile(x))
