"""What the discrete lattice model really has: moduli, wave speeds, Gc and strength (SI).

Everything here is differentiable in the model parameters (C, beta, J's parameters), so
calibration can target the lattice rather than the continuum formulas. For the elastic
properties the energy density is evaluated by the same code as the forces
(`strain_energy_density`) on a small patch under a uniform strain, and autodiff gives
its Hessian.
"""

import jax
import jax.numpy as jnp
import numpy as np

from .._lattice import Lattice, ball_volume, half_offsets, halo_width
from .._model import Model, kernel, pair_energy_weight, strain_energy_density
from .._stability import wave_speeds


def patch_lattice(spacing: float, horizon: float, dim: int = 2, dtype=jnp.float64) -> Lattice:
    """The smallest lattice whose centre node has all its bonds: (2 halo + 1)^d nodes.

    Every bond counts as present, also those leaving the patch: the patch stands for a
    piece of bulk material (only the centre node's bonds are ever read).
    """
    offsets = half_offsets(horizon / spacing, dim)
    shape = (2 * halo_width(offsets) + 1,) * dim
    bonds = np.ones((len(offsets),) + shape, bool)
    return Lattice.create(np.ones(shape, bool), spacing, horizon, intact0=bonds, dtype=dtype)


def _centre_density(model: Model, lattice: Lattice, grad_u):
    """W at the centre node under u = grad_u . x (J/m^3)."""
    coords = jnp.stack(
        jnp.meshgrid(
            *[jnp.asarray(c, lattice.spacing.dtype) for c in lattice.coordinates()], indexing="ij"
        )
    )
    u = jnp.einsum("ij,j...->i...", grad_u, coords)
    W = strain_energy_density(model, lattice, u, lattice.intact0, None)
    return W[(lattice.halo,) * lattice.dim]


def elasticity_tensor(model: Model, lattice: Lattice):
    """C_ijkl (Pa): Hessian of the lattice energy density under a uniform strain at F = 0."""
    d = lattice.dim
    zero = jnp.zeros((d, d), lattice.spacing.dtype)
    return jax.hessian(lambda F: _centre_density(model, lattice, F))(zero)


def moduli_from_tensor(C) -> dict:
    """mu = C_1212, lambda = C_1122, C_1111 and the isotropy ratio C_1111 / (lambda + 2 mu).

    Also Poisson's ratio (2D: lambda/(lambda + 2 mu), plane stress for the 2D Lame pair;
    3D: lambda / (2 (lambda + mu))) and Young's modulus of that isotropic pair.
    """
    d = C.shape[0]
    mu, lam, c11 = C[0, 1, 0, 1], C[0, 0, 1, 1], C[0, 0, 0, 0]
    if d == 2:
        nu = lam / (lam + 2 * mu)
        E = 4 * mu * (lam + mu) / (lam + 2 * mu)
    else:
        nu = lam / (2 * (lam + mu))
        E = mu * (3 * lam + 2 * mu) / (lam + mu)
    return dict(
        shear_modulus=mu,
        lame_lambda=lam,
        C1111=c11,
        isotropy=c11 / (lam + 2 * mu),
        poisson_ratio=nu,
        youngs_modulus=E,
    )


def bond_break_energy(model: Model):
    """Energy (J/m^2, in g's units) a bond takes with it when it fails under the model's law
    (the law's `break_energy`: g(k r_c) for instant breaking, C^+ for the gradual laws)."""
    return model.degradation.break_energy(model.potential)


def lattice_fracture_energy(model: Model, lattice: Lattice, normal=None, *, break_energy=None):
    """Energy per unit crack length (area in 3D) to break every bond crossing a straight line.

    Offset o crosses a line with unit normal n in |o . n| / h bonds per unit length, each
    taking 2 rho_eps V^2 * (break energy) (both ordered pairs). `normal` defaults to y
    (a crack along x); break_energy defaults to `bond_break_energy(model)`.
    """
    d = lattice.dim
    n = np.zeros(d) if normal is None else np.asarray(normal, dtype=np.float64)
    if normal is None:
        n[1] = 1.0
    n = n / np.linalg.norm(n)
    crossings = np.abs(np.asarray(lattice.offsets, dtype=np.float64) @ n)
    energy = bond_break_energy(model) if break_energy is None else break_energy
    w = pair_energy_weight(model, lattice)
    h = lattice.spacing
    return jnp.sum(jnp.asarray(crossings, w.dtype) * w) * energy / h ** (d - 1)


def uniaxial_strength(model: Model, lattice: Lattice, samples: int = 2001):
    """Peak of sigma_xx under uniaxial strain eps_xx = S (Pa): the lattice's tensile strength.

    sigma_xx(S) = sum over the full stencil of rho_eps V sqrt(L) g'(sqrt(L) S e_x^2) e_x^2,
    maximised over S on a fine grid (bonds soften past r_c, so the peak is near the S at
    which the longest bonds reach r_c).
    """
    L = lattice.bond_lengths()
    e = jnp.asarray(lattice.unit_vectors, L.dtype)
    ex2 = e[:, 0] ** 2
    w = 2.0 * kernel(model, lattice) * lattice.node_volume()  # both orders of each offset
    r_c = model.potential.critical_r
    S_top = 4.0 * r_c / jnp.sqrt(jnp.min(L))
    S = jnp.linspace(0.0, 1.0, samples, dtype=L.dtype) * S_top

    def sigma(s):
        r = jnp.sqrt(L) * s * ex2
        return jnp.sum(w * jnp.sqrt(L) * model.potential.dg(r) * ex2)

    return jnp.max(jax.vmap(sigma)(S))


def effective_properties(model: Model, spacing: float, horizon: float, dim: int = 2) -> dict:
    """Moduli, wave speeds, fracture energy (crack along x and at 45 deg) and strength."""
    lattice = patch_lattice(spacing, horizon, dim, dtype=model.density.dtype)
    C = elasticity_tensor(model, lattice)
    out = moduli_from_tensor(C)
    out["tensor"] = C
    out["p_wave_speed"], out["s_wave_speed"] = wave_speeds(C, model.density)
    out["fracture_energy"] = lattice_fracture_energy(model, lattice)
    diag = np.zeros(dim)
    diag[:2] = (-1.0, 1.0)
    out["fracture_energy_45"] = lattice_fracture_energy(model, lattice, diag)
    out["strength"] = uniaxial_strength(model, lattice)
    return out


def continuum_strength(model: Model, horizon: float, dim: int = 2, samples: int = 2001):
    """sigma_F of the continuum model under uniaxial strain along x (Pa), by quadrature.

    sigma_xx(S) = int_{H_eps} rho_eps sqrt(|xi|) g'(sqrt(|xi|) S c^2) c^2 dxi, c the cosine
    between xi and x, maximised over S. For fixed C, beta and J it scales as 1/sqrt(eps):
    the origin of the seed's horizon bound eps <= Gc E / (pi sigma_F^2).
    """
    eps = jnp.asarray(horizon, model.density.dtype)
    s_nodes, s_w = np.polynomial.legendre.leggauss(48)
    s = jnp.asarray(0.5 * (s_nodes + 1))
    ws = jnp.asarray(0.5 * s_w)
    if dim == 2:
        th = np.linspace(0.0, 2 * np.pi, 257)[:-1]
        c2 = jnp.asarray(np.cos(th) ** 2)
        dir_weight = jnp.full(th.size, 2 * np.pi / th.size)
    elif dim == 3:
        mu_nodes, mu_w = np.polynomial.legendre.leggauss(64)  # mu = cos(angle to x)
        c2 = jnp.asarray(mu_nodes**2)
        dir_weight = jnp.asarray(2 * np.pi * mu_w)  # the azimuth integrates to 2 pi
    else:
        raise ValueError(f"dim = {dim}: use 2 or 3.")
    L = s * eps
    rho = model.influence(s) / (eps * ball_volume(dim) * eps**dim)
    radial = ws * rho * jnp.sqrt(L) * L ** (dim - 1) * eps  # dxi = L^(d-1) dL dOmega
    r_c = model.potential.critical_r
    S = jnp.linspace(0.0, 1.0, samples) * 4.0 * r_c / jnp.sqrt(0.05 * eps)

    def sigma(strain):
        r = jnp.sqrt(L)[:, None] * strain * c2[None, :]
        return jnp.sum(radial[:, None] * model.potential.dg(r) * (c2 * dir_weight)[None, :])

    return jnp.max(jax.vmap(sigma)(S))


def strength_factor(model: Model, horizon: float, dim: int = 2):
    """K in sigma_F = K g'(r_c) (1/m^(1/2)): the seed's strength relation in SI for this model.

    Section 8 of the seed ties the strength to the bond strength g'(r_c) through the units
    alone (sigma_F = g_inf g'(r^c) / L^3). In SI the factor is the integral of the kernel
    against the shape of g', computed here from `continuum_strength`; it does not depend on
    the scale of g and falls as 1/sqrt(eps).
    """
    r_c = model.potential.critical_r
    return continuum_strength(model, horizon, dim) / model.potential.dg(r_c)


def horizon_for_strength(model: Model, strength: float, dim: int = 2, reference: float = 1e-2):
    """The horizon (m) at which the continuum model's uniaxial strength is `strength` (Pa).

    With C, beta and J fixed by the moduli and Gc, the strength can only be set through
    eps (sigma_F ~ 1/sqrt(eps)): eps = eps_ref (sigma(eps_ref) / sigma_F)^2.
    """
    s_ref = float(continuum_strength(model, reference, dim))
    return reference * (s_ref / strength) ** 2


def horizon_bound(fracture_energy: float, youngs_modulus: float, strength: float) -> float:
    """The seed's eq. (griffith): eps <= Gc E / (pi sigma_F^2) (m)."""
    return fracture_energy * youngs_modulus / (np.pi * strength**2)
