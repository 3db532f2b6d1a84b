"""Closed-form calibration of the bond potential to elastic moduli and Gc (seed sections 5, 6).

Moduli convention (see README, "Conventions"). The seed writes the quiescent energy
density as W = 2 mu |F|^2 + lambda (tr F)^2 with mu = lambda = g''(0) M_2 / 8 (2D) or
g''(0) M_3 / 10 (3D), M_k = int_0^1 s^k J(s) ds. The force law is -grad of the energy E,
so the stress is dW/dF and the standard Lame moduli of that density are twice the
seed's. pdfrac_jax uses the STANDARD convention everywhere: a user's mu and lambda are
the engineering moduli (W = mu |F|^2 + lambda/2 (tr F)^2), so
  2D: mu = lambda = g''(0) M_2 / 4,    3D: mu = lambda = g''(0) M_3 / 5.
`convention="seed"` reproduces the seed's literal formulas (material twice as stiff).

Fracture energy (both conventions): Gc = C^+ (2 omega_{d-1} / omega_d) M_d.
Bond-based 2D models have nu = 1/3 (plane stress, lambda_2D = mu), 3D ones nu = 1/4.
"""

import functools

import jax.numpy as jnp

from ._errors import SceneError
from ._influence import AbstractInfluence
from ._jit import dispatch_jit
from ._lattice import ball_volume

BOND_BASED_POISSON = {2: 1.0 / 3.0, 3: 0.25}
_CONVENTIONS = ("standard", "seed")


def shear_from_youngs(youngs_modulus: float, dim: int) -> float:
    """mu of a bond-based material with Young's modulus E: 3E/8 (2D), 2E/5 (3D)."""
    nu = BOND_BASED_POISSON[dim]
    return youngs_modulus / (2.0 * (1.0 + nu))


def check_poisson(poisson_ratio: float | None, dim: int, tolerance: float = 0.02) -> None:
    if poisson_ratio is None:
        return
    nu = BOND_BASED_POISSON[dim]
    if abs(poisson_ratio - nu) > tolerance:
        raise SceneError(
            f"material.poisson_ratio = {poisson_ratio!r} cannot be represented: a bond-based "
            f"model in {dim}D has nu = {nu:.4g}. Remove poisson_ratio or set it to {nu:.4g}."
        )


def _formula(fun):
    """A closed-form formula as one small light program: eager arithmetic compiled a
    program per operation. The value goes in as an array (a Python number would be a
    static argument), so every new value reuses the program."""
    program = dispatch_jit(fun, light=True)

    @functools.wraps(fun)
    def call(value, *args, **kwargs):
        return program(jnp.asarray(value), *args, **kwargs)

    return call


@_formula
def bond_stiffness_for(
    shear_modulus, influence: AbstractInfluence, dim: int, convention: str = "standard"
):
    """g''(0) (J/m^3) that gives shear modulus mu (Pa) in the continuum limit."""
    if convention not in _CONVENTIONS:
        raise SceneError(f"model.moduli_convention = {convention!r}; use one of {_CONVENTIONS}.")
    factor = {2: 4.0, 3: 5.0}[dim]
    if convention == "seed":
        factor *= 2.0
    return factor * jnp.asarray(shear_modulus) / influence.moment(dim)


@_formula
def bond_energy_for(fracture_energy, influence: AbstractInfluence, dim: int):
    """C^+ (J/m^2) that gives Gc (J/m^2): Gc = C^+ (2 omega_{d-1} / omega_d) M_d."""
    geometric = 2.0 * ball_volume(dim - 1) / ball_volume(dim)
    return jnp.asarray(fracture_energy) / (geometric * influence.moment(dim))


@_formula
def continuum_shear_modulus(curvature, influence: AbstractInfluence, dim: int):
    """Standard-convention mu = lambda (Pa) of the continuum model with g''(0) = curvature."""
    return jnp.asarray(curvature) * influence.moment(dim) / {2: 4.0, 3: 5.0}[dim]


@_formula
def continuum_fracture_energy(C_plus, influence: AbstractInfluence, dim: int):
    """Gc (J/m^2) of the continuum model with asymptote C^+."""
    return (
        jnp.asarray(C_plus) * 2.0 * ball_volume(dim - 1) / ball_volume(dim) * influence.moment(dim)
    )
