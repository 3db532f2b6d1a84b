"""The bond-potential interface: g(r), r = sqrt(|xi|) S, in SI units (g in J/m^2, r in m^(1/2))."""

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from .._errors import SceneError


def check_positive(name: str, value, fix: str) -> None:
    # Only checked for concrete (host) values: under jit/vmap parameters are tracers.
    try:
        v = float(value)
    except (TypeError, jax.errors.ConcretizationTypeError):
        return
    if not v > 0.0:
        raise SceneError(f"{name} = {v!r} must be positive; {fix}")


class AbstractPotential(eqx.Module):
    """A bond potential g(r) with bounded derivatives (seed eq. (prime)).

    Subclasses implement `g`; `dg` defaults to autodiff of `g`. Every potential
    must also say where its softening starts (`critical_r`, the inflection r_c
    with g''(r_c) = 0) and the energy of a fully failed bond in tension
    (`C_plus`, the asymptote g(r -> +inf)).
    """

    @abc.abstractmethod
    def g(self, r: Float[ArrayLike, "..."]) -> Float[Array, "..."]:
        """Bond energy g(r) in J/m^2."""

    def dg(self, r: Float[ArrayLike, "..."]) -> Float[Array, "..."]:
        """g'(r) in J/m^(5/2); elementwise."""
        return jax.grad(lambda x: jnp.sum(self.g(x)))(jnp.asarray(r))

    def curvature_at_zero(self) -> Float[Array, ""]:
        """g''(0), the small-strain bond stiffness (J/m^3)."""
        return jax.grad(jax.grad(lambda x: self.g(x)))(jnp.zeros(()))

    def g_and_dg(self, r):
        """(g(r), g'(r)); potentials that can share work between the two override this."""
        return self.g(r), self.dg(r)

    def stepped_dg(self, r, *, with_energy: bool):
        """g'(r) as the step computes it: from `g_and_dg` where the step also needs g (it
        tracks energy), else from `dg`. A force that must give the step's bit for bit
        (the reversible adjoint's) reads its slope through this: the two round apart."""
        return self.g_and_dg(r)[1] if with_energy else self.dg(r)

    @property
    @abc.abstractmethod
    def critical_r(self) -> Float[Array, ""]:
        """r_c > 0, inflection point of g in tension (m^(1/2))."""

    @property
    @abc.abstractmethod
    def C_plus(self) -> Float[Array, ""]:
        """Asymptotic energy of a bond in tension, C^+ = g(+inf) (J/m^2)."""

    @abc.abstractmethod
    def scaled(self, length, energy) -> "AbstractPotential":
        """The same potential in units where lengths are divided by `length` (m) and bond
        energies by `energy` (J/m^2): g^(r^) = g(sqrt(length) r^) / energy (seed section 8)."""
