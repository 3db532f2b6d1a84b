"""Prescribed motion of a region: displacement or velocity per component, with a release.

Where it enters velocity Verlet (step n, t -> t + dt; `a` holds the free acceleration
(f + b) / rho at every node, constrained or not):
  1. v_half = v + dt/2 a; on a velocity condition's dofs v_half = V(t + dt/2) (the
     midpoint value: u then moves by the exact integral of a linear V);
     on a displacement condition's dofs v_half = (U(t + dt) - u) / dt;
  2. u' = u + dt v_half (a displacement condition's dofs then set to U(t + dt) exactly);
  3. bonds, forces, a' = (f(u') + b(t + dt)) / rho everywhere;
  4. v' = v_half + dt/2 a'; on a velocity condition's dofs v' = V(t + dt), on a
     displacement condition's dofs v' = v_half.
A condition holds for the steps that start before its release time; after that its
dofs move freely. The reaction R (N/m^3) is what the condition adds to f + b so that the
dofs follow it: rho a_held - (f + b), with a_held = 2 (v' - v_half) / dt the acceleration
of the second half kick (0 for a displacement condition; at t = 0, the first half
kick's, so that the reactions' time integral is the momentum they put in). Its work
per step enters the
external work as rho/2 (v'^2 - v^2) - (F + F')/2 . du per dof (F = f + b), the same
trapezoid that the free dofs' discrete energy balance follows, so a driven run's energy
residual stays at the level of a body-force run's.
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from .._errors import SceneError
from .._loads import AbstractTimeFunction, ConstantInTime

KINDS = ("displacement", "velocity")
AXES = ("x", "y", "z")


class PrescribedMotion(eqx.Module):
    """A displacement (m) or velocity (m/s) imposed on the nodes of a region.

    kind: "displacement" or "velocity" (static); components: the axes held, indices
    into (x, y, z) (static); mask: the nodes held [*grid] (material nodes of the region);
    values: the prescribed value of each held component at each node, before the time
    factor, [n_components, *grid] (m or m/s; a uniform grip holds one number
    everywhere, a rotation or shear a linear profile of the reference position);
    time_function: the factor f(t); release: the time (s) from which the components
    are free again (inf: never); name: how the run file and figures call it (static).
    The prescribed value at node x and time t is values[c, x] f(t).
    """

    kind: str = eqx.field(static=True)
    components: tuple[int, ...] = eqx.field(static=True)
    mask: Bool[Array, "*grid"]
    values: Float[Array, "n_components *grid"]
    time_function: AbstractTimeFunction = ConstantInTime()
    release: Float[Array, ""] = eqx.field(default_factory=lambda: jnp.asarray(jnp.inf))
    name: str = eqx.field(static=True, default="", kw_only=True)

    def __check_init__(self):
        if self.kind not in KINDS:
            raise SceneError(f"motion.kind = {self.kind!r} is not one of {KINDS}.")
        if not self.components or len(set(self.components)) != len(self.components):
            raise SceneError(
                f"motion.components = {list(self.components)} must name each axis once."
            )
        if self.values.shape[:1] != (len(self.components),):
            raise SceneError(
                f"motion {self.name!r}: values has shape {self.values.shape}; it needs one "
                f"row per held component ({len(self.components)}), then the grid."
            )

    def active(self, t) -> Array:
        """Whether the condition holds during a step that starts at t (s)."""
        return t < self.release.astype(t.dtype)

    def value(self, c: int, t) -> Array:
        """The prescribed value of held component number c (its row) at time t, [*grid],
        in the precision of t (the run's)."""
        return self.values[c].astype(t.dtype) * self.time_function(t).astype(t.dtype)

    def held_acceleration(self, c: int, state, dt) -> Array:
        """The acceleration (m/s^2, [*grid]) of the held component number c in the half
        kick that ends at the state: 2 (V(t) - V(t - dt/2)) / dt for a velocity
        condition, 0 for a displacement one; at the first state (step 0) the half kick
        that starts there: 2 (v_half - v) / dt, v_half = V(dt/2) or (U(dt) - u) / dt."""
        t = state.time
        axis = self.components[c]
        if self.kind == "velocity":
            later = (self.value(c, t) - self.value(c, t - 0.5 * dt)) * (2.0 / dt)
            v_half = self.value(c, t + 0.5 * dt)
        else:
            later = jnp.zeros(self.values.shape[1:], t.dtype)
            v_half = (self.value(c, t + dt) - state.u[axis]) * (1.0 / dt)
        if_first = (v_half - state.v[axis]) * (2.0 / dt)
        return jnp.where(state.step == 0, if_first, later)

    def scaled(self, length, time) -> "PrescribedMotion":
        """In units of length (m) and time (s): displacements / length, velocities x
        time / length."""
        factor = 1.0 / length if self.kind == "displacement" else time / length
        return PrescribedMotion(
            self.kind,
            self.components,
            self.mask,
            self.values * factor,
            self.time_function.scaled(time),
            self.release / time,
            name=self.name,
        )


def _held(motion: PrescribedMotion, t) -> Array:
    return motion.mask & motion.active(t)


def hold_half_step(motions, u, v_half, t, dt):
    """Step 1: v_half on the held dofs (a [d, *grid] field returned)."""
    rows = list(v_half)
    for m in motions:
        held = _held(m, t)
        for row, c in enumerate(m.components):
            if m.kind == "velocity":
                target = m.value(row, t + 0.5 * dt)
            else:
                target = (m.value(row, t + dt) - u[c]) * (1.0 / dt)
            rows[c] = jnp.where(held, target.astype(v_half.dtype), rows[c])
    return jnp.stack(rows)


def hold_positions(motions, u_new, t, dt):
    """Step 2: a displacement condition's dofs land on U(t + dt) exactly."""
    if all(m.kind != "displacement" for m in motions):
        return u_new
    rows = list(u_new)
    for m in motions:
        if m.kind != "displacement":
            continue
        held = _held(m, t)
        for row, c in enumerate(m.components):
            rows[c] = jnp.where(held, m.value(row, t + dt).astype(u_new.dtype), rows[c])
    return jnp.stack(rows)


def hold_velocities(motions, v_new, v_half, t, dt):
    """Step 4: v' on the held dofs."""
    rows = list(v_new)
    for m in motions:
        held = _held(m, t)
        for row, c in enumerate(m.components):
            target = m.value(row, t + dt) if m.kind == "velocity" else v_half[c]
            rows[c] = jnp.where(held, target.astype(v_new.dtype), rows[c])
    return jnp.stack(rows)


def held_mask(motions, t, dim: int, like) -> Array:
    """[d, *grid]: 1 where a dof is held during the step that starts at t, else 0."""
    rows = [jnp.zeros(like.shape[1:], like.dtype) for _ in range(dim)]
    for m in motions:
        held = _held(m, t).astype(like.dtype)
        for c in m.components:
            rows[c] = jnp.maximum(rows[c], held)
    return jnp.stack(rows)


def reaction_work(motions, density, volume, v_old, v_new, a_old, a_new, du, t):
    """The work of the conditions in a step, per node [*grid] (J/m in 2D): on each held
    dof rho/2 (v'^2 - v^2) - rho (a + a')/2 . du, with a = (f + b) / rho the free
    accelerations before and after the step."""
    mask = held_mask(motions, t, v_old.shape[0], v_old)
    per_dof = mask * (0.5 * (v_new * v_new - v_old * v_old) - 0.5 * (a_old + a_new) * du)
    return (density * volume) * sum(per_dof[c] for c in range(v_old.shape[0]))


def reactions(sim, state) -> dict[str, Array]:
    """Per condition, the force it exerts on the body and the mean displacement of its
    nodes: {"force": [n_motions, d] (N/m in 2D, N in 3D), "displacement": [n_motions,
    d] (m)}; zero in the components a condition does not hold, and the force zero once
    it is released."""
    dim = sim.lattice.dim
    rho = sim.model.density
    volume = sim.lattice.node_volume()
    u = sim.absolute(state.u, state.time)
    dtype = state.u.dtype
    # The state at t ends a step that started at t - dt: the condition held it if it
    # was active then.
    t_start = (state.step - 1).astype(sim.dt.dtype) * sim.dt  # as the step computed it
    forces, displacements = [], []
    for m in sim.motions:
        held = (m.mask & m.active(t_start)).astype(dtype)
        count = jnp.maximum(jnp.sum(m.mask.astype(dtype)), 1.0)
        force = [jnp.zeros((), dtype)] * dim
        for row, c in enumerate(m.components):
            a_held = m.held_acceleration(row, state, sim.dt).astype(dtype)
            density_of_force = rho * (a_held - state.a[c])
            force[c] = volume * jnp.sum(held * density_of_force)
        forces.append(jnp.stack(force))
        displacements.append(
            jnp.stack([jnp.sum(jnp.where(m.mask, u[c], 0.0)) / count for c in range(dim)])
        )
    return dict(force=jnp.stack(forces), displacement=jnp.stack(displacements))


def check_overlaps(motions, names=None) -> None:
    """Two conditions on the same component of a node are refused, naming both."""
    import numpy as np

    names = names or [m.name or f"motion[{i}]" for i, m in enumerate(motions)]
    for i, a in enumerate(motions):
        for j in range(i):
            b = motions[j]
            shared = set(a.components) & set(b.components)
            if not shared:
                continue
            both = np.asarray(a.mask) & np.asarray(b.mask)
            if both.any():
                axes = ", ".join(AXES[c] for c in sorted(shared))
                raise SceneError(
                    f"{names[i]} and {names[j]} both hold component {axes} of {int(both.sum())} "
                    "node(s); give each node one condition per component (shrink a region, "
                    "or hold different components)."
                )
