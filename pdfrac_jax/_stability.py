"""Linearised lattice dynamics: dispersion, exact velocity-Verlet stability limit, wave speeds.

For the intact lattice, small displacements u = a exp(i k.x) give
  rho omega^2 a = D(k) a,  D(k) = sum_{o in full stencil} c_o (1 - cos(k . xi_o)) e_o e_o^T,
  c_o = 2 rho_eps(L) g''(0) V / L.
Velocity Verlet is stable iff omega dt <= 2 for every mode, so dt_max = 2 / max_k omega(k).
Free boundaries and broken bonds only remove positive terms, so the bulk symbol bounds
every finite body; softening (g'' < g''(0) past r = 0) only lowers stiffness.
"""

import jax.numpy as jnp
import numpy as np

from ._jit import dispatch_jit
from ._lattice import Lattice
from ._model import Model, kernel


def _bond_stiffness(model: Model, lattice: Lattice):
    L = lattice.bond_lengths()
    return (
        2.0
        * kernel(model, lattice)
        * model.potential.curvature_at_zero()
        * (lattice.node_volume() / L)
    )


def dispersion_matrix(model: Model, lattice: Lattice, wavevectors):
    """D(k) / rho, shape [..., d, d], for wavevectors k of shape [..., d] (rad/m).

    Its eigenvalues are omega^2 (rad^2/s^2).
    """
    k = jnp.asarray(wavevectors)
    c = _bond_stiffness(model, lattice)
    xi = jnp.asarray(lattice.offsets, dtype=k.dtype) * lattice.spacing  # [n, d]
    e = jnp.asarray(lattice.unit_vectors, dtype=k.dtype)
    phase = jnp.tensordot(k, xi, axes=([-1], [-1]))  # [..., n]
    # Half stencil: the reverse offset gives the same term, hence the factor 2.
    weight = 2.0 * c * (1.0 - jnp.cos(phase))
    eet = e[:, :, None] * e[:, None, :]
    return jnp.tensordot(weight, eet, axes=([-1], [0])) / model.density


def max_frequency(model: Model, lattice: Lattice, samples: int | None = None):
    """max_k omega(k) over a uniform sampling of the Brillouin zone [0, pi/h]^d (rad/s).

    The lattice is symmetric under axis reflections, so one orthant suffices; the
    sampling includes the zone edges, where the maximum sits for these stencils.
    """
    d = lattice.dim
    if samples is None:
        samples = 97 if d == 2 else 25
    h = lattice.spacing
    axis = jnp.linspace(0.0, 1.0, samples, dtype=h.dtype) * (jnp.pi / h)
    grid = jnp.stack(jnp.meshgrid(*([axis] * d), indexing="ij"), axis=-1).reshape(-1, d)
    eig = jnp.linalg.eigvalsh(dispersion_matrix(model, lattice, grid))
    return jnp.sqrt(jnp.max(eig))


@dispatch_jit(light=True)
def stable_time_step(model: Model, lattice: Lattice, samples: int | None = None):
    """Exact stability limit of velocity Verlet for the linearised lattice.

    Arguments:
        model, lattice: the model on its lattice.
        samples: Brillouin-zone samples per axis (default 97 in 2D, 25 in 3D).

    Returns:
        2 / omega_max (s), omega_max the largest frequency of the lattice's symbol.
    """
    return 2.0 / max_frequency(model, lattice, samples)


def silling_askari_time_step(model: Model, lattice: Lattice):
    """The usual bound sqrt(2 rho / sum_j V_j c_j) (conservative; for comparison only)."""
    c = _bond_stiffness(model, lattice)
    return jnp.sqrt(2.0 * model.density / (2.0 * jnp.sum(c)))


def lattice_elasticity_tensor(model: Model, lattice: Lattice):
    """C_ijkl of the discrete model under uniform strain (Cauchy-Born), Pa.

    C_ijkl = sum_{full stencil} rho_eps V g''(0) L e_i e_j e_k e_l; it equals
    d^2 W / dF dF of the lattice energy density at F = 0.
    """
    L = lattice.bond_lengths()
    e = jnp.asarray(lattice.unit_vectors, dtype=L.dtype)
    w = 2.0 * kernel(model, lattice) * lattice.node_volume() * model.potential.curvature_at_zero()
    w = w * L
    return jnp.einsum("n,ni,nj,nk,nl->ijkl", w, e, e, e, e)


def wave_speeds(C, density, direction=None):
    """(c_P, c_S) in m/s along `direction` (default x) from the acoustic tensor of C (Pa).

    A_ik = C_ijkl n_j n_l / rho; c_S is the smallest speed.
    """
    d = C.shape[0]
    n = np.zeros(d) if direction is None else np.asarray(direction, dtype=np.float64)
    if direction is None:
        n[0] = 1.0
    n = jnp.asarray(n / np.linalg.norm(n), dtype=C.dtype)
    eig = jnp.linalg.eigvalsh(jnp.einsum("ijkl,j,l->ik", C, n, n) / density)
    return jnp.sqrt(eig[-1]), jnp.sqrt(eig[0])


def long_wave_speeds(model: Model, lattice: Lattice, direction=None):
    """(c_P, c_S) in m/s of the discrete lattice in the limit k -> 0 along `direction`."""
    return wave_speeds(lattice_elasticity_tensor(model, lattice), model.density, direction)
