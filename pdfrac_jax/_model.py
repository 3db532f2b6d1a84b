"""The seed's nonlocal model on a lattice: two-point strain, kernel, forces and energies (SI).

For a bond x -> y = x + xi, L = |xi|, e = xi / L:
  S = (u(y) - u(x)) . e / L,  r = sqrt(L) S,
  rho_eps(L) = J(L / eps) / (eps * omega_d eps^d),
  force on x per unit volume of x and y: f = 2 rho_eps / sqrt(L) gamma g'(r) e,
  elastic energy (each ordered pair counted): E = sum_x sum_y rho_eps gamma g(r) V_x V_y.
Nodes carry the volume V = h^d. In 2D everything is per unit thickness (E in J/m).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax
from jaxtyping import Array, Bool, Float

from ._contact import PenaltyContact
from ._degradation import AbstractDegradation, InstantBreak
from ._errors import SceneError
from ._influence import AbstractInfluence, LinearInfluence
from ._lattice import Lattice, ball_volume
from ._potential import AbstractPotential
from ._rows import uses_rows


class Model(eqx.Module):
    """Constitutive model: potential g, influence J, degradation gamma and mass density
    (kg/m^3); contact between unbonded nodes (`PenaltyContact`) or None."""

    potential: AbstractPotential
    density: Float[Array, ""]
    influence: AbstractInfluence = LinearInfluence()
    degradation: AbstractDegradation = InstantBreak()
    contact: PenaltyContact | None = None

    def __check_init__(self):
        try:
            rho = float(self.density)
        except TypeError:
            return
        if not rho > 0:
            raise SceneError(f"material.density = {rho!r} must be positive (kg/m^3).")


def kernel(model: Model, lattice: Lattice) -> Float[Array, " bonds"]:
    """rho_eps(L_k) for each offset, in 1/m^(d+1)."""
    eps = lattice.horizon
    d = lattice.dim
    L = lattice.bond_lengths()
    return model.influence(L / eps) / (eps * ball_volume(d) * eps**d)


def bond_r(
    lattice: Lattice, u: Float[Array, "dim *grid"], *, extended: bool = False
) -> list[Float[Array, "*grid"]]:
    """r = sqrt(L) S for every half bond (a list over offsets).

    extended=True: on the extended domain (the grid plus a halo of width lattice.halo,
    where u = 0), from one copy of u padded by twice the halo; `force_density` then
    reads every reverse bond by a slice instead of padding each bond array.
    """
    p = lattice.halo
    pad, margin = (2 * p, p) if extended else (p, 0)
    padded = lattice.pad(u, pad)
    lead = u.ndim - lattice.dim
    base = padded[lattice.window((0,) * lattice.dim, lead, pad, margin)] if extended else u
    # One reciprocal per offset, then a multiply per bond (not a division per bond).
    inv_sqrt_L = lax.rsqrt(lattice.bond_lengths())
    e = lattice.unit_vectors
    out = []
    for k, offset in enumerate(lattice.offsets):
        du = padded[lattice.window(offset, lead, pad, margin)] - base
        stretch = sum(float(e[k, c]) * du[c] for c in lattice.stretch_components(k))
        out.append(stretch * inv_sqrt_L[k])
    return out


def bond_gamma(model: Model, lattice: Lattice, intact, history) -> list[Float[Array, "*grid"]]:
    r_c = model.potential.critical_r
    dtype = lattice.spacing.dtype
    return [
        model.degradation.gamma(intact[k], None if history is None else history[k], r_c).astype(
            dtype
        )
        for k in range(len(lattice.offsets))
    ]


def force_density(
    model: Model, lattice: Lattice, r: list, gamma: list, dg: list | None = None
) -> Float[Array, "dim *grid"]:
    """Internal force per unit volume (N/m^3): sum_y f(y, x) V_y, for given r and gamma.

    r, gamma (and dg) on the grid, or all on the extended domain (`bond_r(...,
    extended=True)`, gamma zero in the halo): the stepper's layout (3.55 vs 4.63 ms per
    float32 step on the paper grid).
    dg: g'(r) per offset when the caller already has it (the stepper shares the work of
    g and g' for the energy sums).
    """
    coef = force_coefficients(model, lattice)
    contact = contact_terms(model, lattice, r[0].shape != lattice.shape)
    mags = []
    for k in range(len(lattice.offsets)):
        slope = model.potential.dg(r[k]) if dg is None else dg[k]
        mag = coef[k] * gamma[k] * slope
        if contact is not None:  # the unbonded pairs' repulsion, in the same pass
            law, onset, in_body = contact
            mag = mag + coef[k] * law.slope(model.potential, r[k], onset[k], gamma[k], in_body[k])
        mags.append(mag)
    mags = gathered_magnitudes(lattice, mags, contact=contact is not None)
    return bond_divergence(lattice, mags, tangent_once=model.degradation.tangent_once)


def gathered_magnitudes(lattice: Lattice, mags: list, *, contact: bool = False) -> list:
    """The bond magnitudes as the force's gathers read them: above `FUSED_MAX_OFFSETS`
    half offsets, with contact or where the lattice says (`magnitudes_once`), made once,
    as one array behind a barrier. Fused into the gathers, each shifted read of each
    force component redid the bond's stretch and law (float32 step 3x faster in 3D at
    m = 2 and in 2D at m = 4; -8% with contact; at m = 3 the reversible adjoint's forward
    run on the small plate from 1.18-1.27x to 0.76-0.80x the float run's time). Every pass
    that must give the step's force bit for bit reads them through this."""
    if contact or lattice.magnitudes_once or len(lattice.offsets) > FUSED_MAX_OFFSETS:
        return made_once(mags)
    return mags


#: How many half offsets' bond arrays `made_once` stacks together.
MADE_ONCE_GROUP = 8


def offset_groups(n_offsets: int) -> list[slice]:
    """The half offsets in consecutive groups of `MADE_ONCE_GROUP`."""
    return [
        slice(i, min(i + MADE_ONCE_GROUP, n_offsets)) for i in range(0, n_offsets, MADE_ONCE_GROUP)
    ]


def stacked_once(arrays: list) -> list:
    """Per-offset bond arrays computed once, behind a barrier, as the stacks of
    `offset_groups`. A stack of more offsets (46 in 3D at m = 3) was not fused with its
    operands: XLA computed each offset apart and copied them into the stack (3.3 ms of a
    34 ms step on 48^3 nodes)."""
    return lax.optimization_barrier([jnp.stack(arrays[g]) for g in offset_groups(len(arrays))])


def made_once(arrays: list) -> list:
    """`stacked_once`, returned as the list of the stacks' rows (one per offset)."""
    return [row for group in stacked_once(arrays) for row in group]


#: The most half offsets whose force magnitudes stay fused into the force's gathers: the
#: 2D stencils up to m = 3 (12 half offsets), where the fused step is as fast and its run
#: files keep their bits. Above it (3D from m = 2, 2D from m = 3.5) they are made once.
FUSED_MAX_OFFSETS = 12


def contact_terms(model: Model, lattice: Lattice, extended: bool):
    """(contact, its onset r per offset, pairs in the body per offset) or None."""
    if model.contact is None:
        return None
    in_body = lattice.bonds_in_body(extended=extended)
    return model.contact, model.contact.onset(lattice), in_body


def force_coefficients(model: Model, lattice: Lattice) -> Float[Array, " bonds"]:
    """2 rho_eps V / sqrt(L) per offset: a bond's force magnitude over gamma g'(r)."""
    return 2.0 * kernel(model, lattice) * lattice.node_volume() / jnp.sqrt(lattice.bond_lengths())


def internal_force(model: Model, lattice: Lattice, u, intact, history) -> Float[Array, "dim *grid"]:
    """The internal force density at u with a given bond state (a plain forward pass)."""
    if uses_rows(lattice):
        return _bond_rows.internal_force(model, lattice, u, intact, history)
    return force_density(
        model, lattice, bond_r(lattice, u), bond_gamma(model, lattice, intact, history)
    )


def bond_divergence(
    lattice: Lattice, mags: list, *, tangent_once: bool = False
) -> Float[Array, "dim *grid"]:
    """sum_k e_k (m_k(x) - m_k(x - o_k)) at each node: bond magnitudes m_k (on the grid
    or the extended domain) to node vectors. The force is this of its bond magnitudes;
    the transpose of `bond_r` is minus this of r / sqrt(L) (the reversible adjoint's).

    tangent_once: in forward mode, make the magnitudes' tangents as one array first.
    Fused into the gather, each bond's tangent was recomputed at every shifted read and
    component where gamma has a tangent (the time-integrated law: a jvp cost 10x the
    step, 2x with it); it costs autodiff's reverse mode 10-20% and memory, so the law
    says (`tangent_once`)."""
    if not tangent_once:
        return _divergence(lattice, mags)

    @jax.custom_jvp
    def divergence(mags):
        return _divergence(lattice, mags)

    @divergence.defjvp
    def _tangent(primals, tangents):
        (mags,), (dmags,) = primals, tangents
        stacked = lax.optimization_barrier(jnp.stack(dmags))
        return divergence(mags), _divergence(lattice, list(stacked))

    return divergence(list(mags))


def _divergence(lattice: Lattice, mags: list) -> Float[Array, "dim *grid"]:
    e = lattice.unit_vectors
    # The bond k at i pushes i by +e_k mag and i + o_k by -e_k mag. Each node gathers
    # its reverse share by a shifted read of mag (no scatter), one component at a time
    # (a stacked [d, *grid] force per bond makes XLA redo the bond's work per component).
    extended = mags[0].shape != lattice.shape
    own = [lattice.interior(m) if extended else m for m in mags]
    incoming = [lattice.incoming(mags[k], k) for k in range(len(mags))]
    taken = [lattice.stretch_components(k) for k in range(len(mags))]
    return jnp.stack(
        [
            sum(float(e[k, c]) * (own[k] - incoming[k]) for k in range(len(mags)) if c in taken[k])
            for c in range(lattice.dim)
        ]
    )


def pair_energy_weight(model: Model, lattice: Lattice) -> Float[Array, " bonds"]:
    """2 rho_eps V^2: the weight of one half bond's g in the total energy (both orders)."""
    return 2.0 * kernel(model, lattice) * lattice.node_volume() ** 2


def elastic_energy(model: Model, lattice: Lattice, u, intact, history) -> Float[Array, ""]:
    """E = sum_x sum_y rho_eps gamma g(r) V V (J/m in 2D, J in 3D), plus the contact
    penalty's energy with contact on."""
    if uses_rows(lattice):
        return _rows_elastic_energy(model, lattice, u, intact, history)
    r = bond_r(lattice, u)
    gamma = bond_gamma(model, lattice, intact, history)
    w = pair_energy_weight(model, lattice)
    E = sum(w[k] * jnp.sum(gamma[k] * model.potential.g(r[k])) for k in range(len(r)))
    contact = contact_terms(model, lattice, False)
    if contact is not None:  # the penalty's energy (contact forces are -grad of it)
        law, onset, in_body = contact
        energy = [
            law.energy(model.potential, r[k], onset[k], gamma[k], in_body[k]) for k in range(len(r))
        ]
        E = E + sum(w[k] * jnp.sum(energy[k]) for k in range(len(r)))
    return E


def strain_energy_density(model: Model, lattice: Lattice, u, intact, history):
    """W(x) = sum_y rho_eps gamma g(r) V_y (J/m^3), seed eq. (energydensity)."""
    if uses_rows(lattice):
        V = lattice.node_volume()

        def terms(r, gamma, ends, bonds, consts):
            return (consts[3] / (2.0 * V) * gamma * model.potential.g(r),)

        (W,) = _bond_rows.bond_sums(model, lattice, u, intact, history, terms, ("add",))
        return jnp.where(lattice.material, W, 0.0)
    r = bond_r(lattice, u)
    gamma = bond_gamma(model, lattice, intact, history)
    rho = kernel(model, lattice) * lattice.node_volume()
    vals = [rho[k] * gamma[k] * model.potential.g(r[k]) for k in range(len(r))]
    return jnp.where(lattice.material, lattice.to_nodes(vals), 0.0)


def strain_concentration(model: Model, lattice: Lattice, u, intact: Bool[Array, "..."]):
    """Z(x) = max over intact bonds at x of r / r_c (seed eq. (Z)); 0 where no bond is left."""
    r_c = model.potential.critical_r
    if uses_rows(lattice):

        def terms(r, gamma, ends, bonds, consts):
            return (jnp.where(bonds[0], r / r_c, -jnp.inf),)

        (z,) = _bond_rows.bond_sums(
            model, lattice, u, intact, None, terms, ("max",), with_gamma=False
        )
    else:
        r = bond_r(lattice, u)
        vals = [jnp.where(intact[k], r[k] / r_c, -jnp.inf) for k in range(len(r))]
        z = lattice.to_nodes(vals, reduce="max")
    return jnp.where(jnp.isfinite(z) & lattice.material, z, 0.0)


def node_damage(model: Model, lattice: Lattice, intact, history):
    """Fraction of a node's bond weight J(|xi|/eps) lost (pre-crack bonds count as broken)."""
    if uses_rows(lattice):

        def terms(r, gamma, ends, bonds, consts):
            weight = jnp.where(ends[0] & ends[1], consts[4], 0.0)
            return (weight, weight * (1.0 - gamma))

        total, lost = _bond_rows.bond_sums(
            model, lattice, None, intact, history, terms, ("add",) * 2
        )
        return jnp.where(total > 0, lost / jnp.where(total > 0, total, 1.0), 0.0)
    gamma = bond_gamma(model, lattice, intact, history)
    in_body = lattice.bonds_in_body()
    J = model.influence(lattice.bond_lengths() / lattice.horizon)
    dtype = lattice.spacing.dtype
    total = lattice.to_nodes([J[k] * in_body[k].astype(dtype) for k in range(len(gamma))])
    lost = lattice.to_nodes(
        [J[k] * in_body[k].astype(dtype) * (1.0 - gamma[k]) for k in range(len(gamma))]
    )
    return jnp.where(total > 0, lost / jnp.where(total > 0, total, 1.0), 0.0)


def failure_and_process_zone(model: Model, lattice: Lattice, intact, history):
    """(F, P): seed's failure energy (bonds failed since t = 0, C^+ each) and process-zone energy.

    F = sum over failed bonds of rho_eps C^+ V V (both orders); bonds cut by a pre-crack
    are excluded (they never carried energy). P = sum over degrading bonds (0 < gamma < 1)
    of rho_eps C^+ (1 - gamma) V V.
    """
    C_plus = model.potential.C_plus
    if uses_rows(lattice):

        def terms(r, gamma, ends, bonds, consts):
            w = consts[3] * C_plus
            failed = w * (bonds[2] & ~bonds[0]).astype(gamma.dtype)
            process = w * jnp.where(bonds[0] & (gamma < 1.0), 1.0 - gamma, 0.0)
            return ((failed, None), (process, None))

        sums = _bond_rows.bond_sums(model, lattice, None, intact, history, terms, ("add",) * 2)
        return tuple(jnp.sum(x) for x in sums)
    gamma = bond_gamma(model, lattice, intact, history)
    w = pair_energy_weight(model, lattice) * C_plus
    dtype = lattice.spacing.dtype
    failed = sum(
        w[k] * jnp.sum((lattice.intact0[k] & ~intact[k]).astype(dtype)) for k in range(len(gamma))
    )
    process = sum(
        w[k] * jnp.sum(jnp.where(intact[k] & (gamma[k] < 1.0), 1.0 - gamma[k], 0.0))
        for k in range(len(gamma))
    )
    return failed, process


def _rows_elastic_energy(model: Model, lattice: Lattice, u, intact, history):
    def terms(r, gamma, ends, bonds, consts):
        w = consts[3]
        value = w * gamma * model.potential.g(r)
        if model.contact is not None:
            in_body = ends[0] & ends[1]
            value = value + w * model.contact.energy(model.potential, r, consts[5], gamma, in_body)
        return ((value, None),)

    (E,) = _bond_rows.bond_sums(model, lattice, u, intact, history, terms, ("add",))
    return jnp.sum(E)


from . import _bond_rows  # noqa: E402  (it reads this module's coefficients)
