"""Prescribed motion of a region: displacement or velocity per component, with a release.

Where it enters velocity Verlet (step n, t -> t + dt; `a` holds the free acceleration
(f + b) / rho at every node, constrained or not):
  1. v_half = v + dt/2 a; on a velocity condition's dofs v_half = V(t + dt/2) (the
     midpoint value: u then moves by the exact integral of a linear V);
     on a displacement condition's dofs v_half = (U(t + dt) - u) / dt;
  2. u' = u + dt v_half (a displacement condition's dofs then set to U(t + dt) exactly;
     the code writes the held u' directly, on the condition's box, and never stores
     v_half: a held v_half would cost a pass over the grid per step);
  3. bonds, forces, a' = (f(u') + b(t + dt)) / rho everywhere;
  4. v' = v_half + dt/2 a'; on a velocity condition's dofs v' = V(t + dt), on a
     displacement condition's dofs v' = v_half.
A condition holds for the steps that start before its release time; after that its
dofs move freely. The reaction R (N/m^3) is what the condition adds to f + b so that the
dofs follow it: rho a_held - (f + b), with a_held = 2 (v' - v_half) / dt the acceleration
of the second half kick (0 for a displacement condition; at t = 0, the first half
kick's, so that the reactions' time integral is the momentum they put in). Its work
per step enters the external work as rho/2 (v'^2 - v^2) - (F + F')/2 . du per dof
(F = f + b), the same trapezoid that the free dofs' discrete energy balance follows, so
a driven run's energy residual stays at the level of a body-force run's.
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from .._errors import SceneError
from .._loads import AbstractTimeFunction, ConstantInTime
from ._box import bounding_box, embed, put, window

KINDS = ("displacement", "velocity")
AXES = ("x", "y", "z")


class PrescribedMotion(eqx.Module):
    """A displacement (m) or velocity (m/s) imposed on the nodes of a region.

    Build it with `PrescribedMotion(kind, components, mask, values, time_function,
    release, name=...)`: kind "displacement" or "velocity"; components, the axes held
    (indices into x, y, z); mask, the nodes held [*grid] (host booleans: material nodes
    of the region); values, the prescribed value of each held component at each node
    before the time factor, [n_components, *grid] (m or m/s; a grip holds one number, a
    rotation or shear a linear profile of the reference position); time_function, the
    factor f(t); release, the time (s) from which the components are free again (inf:
    never); name, how the run file and figures call it. The value at node x and time t
    is values[c, x] f(t).

    Stored on the bounding box of the mask only (`box`, static; `mask` and `values`
    cropped to it), so a grip costs its band per step, not the grid.
    """

    kind: str = eqx.field(static=True)
    components: tuple[int, ...] = eqx.field(static=True)
    box: tuple[tuple[int, int], ...] = eqx.field(static=True)
    mask: Bool[Array, "*box"]
    values: Float[Array, "n_components *box"]
    time_function: AbstractTimeFunction
    release: Float[Array, ""]
    name: str = eqx.field(static=True)

    def __init__(
        self,
        kind: str,
        components,
        mask,
        values,
        time_function: AbstractTimeFunction | None = None,
        release=float("inf"),
        *,
        name: str = "",
        box=None,
    ):
        self.kind = kind
        self.components = tuple(int(c) for c in components)
        self.name = name
        if box is None:  # full-grid mask and values: crop them to the mask's box
            box = bounding_box(mask)
            values = jnp.asarray(values)[window(box, 1)]
            mask = jnp.asarray(np.asarray(mask, bool)[window(box)])
        self.box = tuple((int(a), int(b)) for a, b in box)
        self.mask = jnp.asarray(mask)
        self.values = jnp.asarray(values)
        self.time_function = ConstantInTime() if time_function is None else time_function
        self.release = jnp.asarray(release)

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

    def full_mask(self, shape) -> np.ndarray:
        """The held nodes on the whole grid (host booleans)."""
        out = np.zeros(shape, bool)
        out[window(self.box)] = np.asarray(self.mask)
        return out

    def on_grid(self, shape) -> "PrescribedMotion":
        """The same condition stored on the whole grid (for a grid split over devices,
        whose slabs each hold their own part of it)."""
        mask = embed(self.mask, self.box, shape, fill=False)
        return self.reboxed(mask, embed(self.values, self.box, shape, lead=1))

    def reboxed(self, mask, values) -> "PrescribedMotion":
        """The condition with these arrays, its box their whole extent (a slab's part
        of a whole-grid condition inside `shard_map`)."""
        whole = tuple((0, n) for n in mask.shape)
        return PrescribedMotion(
            self.kind,
            self.components,
            mask,
            values,
            self.time_function,
            self.release,
            name=self.name,
            box=whole,
        )

    def active(self, t) -> Array:
        """Whether the condition holds during a step that starts at t (s)."""
        return t < self.release.astype(t.dtype)

    def value(self, c: int, t) -> Array:
        """The prescribed value of held component number c (its row) at time t, [*box],
        in the precision of t (the run's)."""
        return self.values[c].astype(t.dtype) * self.time_function(t).astype(t.dtype)

    def half_step_velocity(self, c: int, u, t, dt) -> Array:
        """v_half of held component number c on the box in the step that starts at t
        from u: V(t + dt/2), or (U(t + dt) - u) / dt for a displacement condition."""
        if self.kind == "velocity":
            return self.value(c, t + 0.5 * dt)
        axis = self.components[c]
        return (self.value(c, t + dt) - u[axis][window(self.box)]) * (1.0 / dt)

    def held_acceleration(self, c: int, state, dt) -> Array:
        """The acceleration (m/s^2, [*box]) of the held component number c in the half
        kick that ends at the state: 2 (V(t) - V(t - dt/2)) / dt for a velocity
        condition, 0 for a displacement one; at the first state (step 0) the half kick
        that starts there: 2 (v_half - v) / dt."""
        t = state.time
        if self.kind == "velocity":
            later = (self.value(c, t) - self.value(c, t - 0.5 * dt)) * (2.0 / dt)
        else:
            later = jnp.zeros(self.values.shape[1:], t.dtype)
        v_half = self.half_step_velocity(c, state.u, t, dt)
        if_first = (v_half - state.v[self.components[c]][window(self.box)]) * (2.0 / dt)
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
            box=self.box,
        )


def _held(motion: PrescribedMotion, t) -> Array:
    return motion.mask & motion.active(t)


def _hold(field, motion, c, held, target):
    """field with component c of the motion's box set to target where held."""
    w = window(motion.box)
    part = jnp.where(held, target.astype(field.dtype), field[c][w])
    return put(field, ((c, c + 1),) + motion.box, part[None])


def _hold_each(motions, field, t, target):
    """field with every held component set, on each motion's box, to target(m, row, c)
    (None: that motion leaves the field alone)."""
    for m in motions:
        held = _held(m, t)
        for row, c in enumerate(m.components):
            value = target(m, row, c)
            if value is not None:
                field = _hold(field, m, c, held, value)
    return field


def hold_positions(motions, u_old, u_new, t, dt):
    """Steps 1-2 on the held dofs: u' = u + dt v_half with the held v_half (a
    displacement condition's dofs set to U(t + dt) exactly). Only u' (which the step
    keeps anyway) is written, on each motion's box: the free v_half stays a fused
    expression."""

    def target(m, row, c):
        if m.kind == "displacement":
            return m.value(row, t + dt)
        return u_old[c][window(m.box)] + dt * m.half_step_velocity(row, u_old, t, dt)

    return _hold_each(motions, u_new, t, target)


def hold_velocities(motions, u_old, v_new, t, dt):
    """Step 4 on the held dofs: v' = V(t + dt), or the held v_half for a displacement
    condition."""

    def target(m, row, c):
        if m.kind == "velocity":
            return m.value(row, t + dt)
        return m.half_step_velocity(row, u_old, t, dt)

    return _hold_each(motions, v_new, t, target)


def hold_start(motions, u, v):
    """The state at t = 0 on the held dofs: u = U(0) for a displacement condition, v =
    V(0) for a velocity condition (the other field as given)."""
    zero = jnp.zeros((), u.dtype)

    def of_kind(kind):
        return lambda m, row, c: m.value(row, zero) if m.kind == kind else None

    u = _hold_each(motions, u, zero, of_kind("displacement"))
    return u, _hold_each(motions, v, zero, of_kind("velocity"))


def add_reaction_work(motions, density, volume, v_old, v_new, a_old, a_new, du, t, pending):
    """`pending` (per node, J/m in 2D) plus the work of the conditions in a step: on each
    held dof rho/2 (v'^2 - v^2) - rho (a + a')/2 . du, with a = (f + b) / rho the free
    accelerations before and after the step; each motion adds on its own box only (a
    dof held by two motions is refused at build)."""
    for m in motions:
        w = window(m.box)
        held = _held(m, t).astype(v_old.dtype)
        part = sum(
            0.5 * (v_new[c][w] * v_new[c][w] - v_old[c][w] * v_old[c][w])
            - 0.5 * (a_old[c][w] + a_new[c][w]) * du[c][w]
            for c in m.components
        )
        pending = put(pending, m.box, pending[w] + (density * volume) * held * part)
    return pending


def reactions(sim, state) -> dict[str, Array]:
    """Per condition, the force it exerts on the body and the mean displacement of its
    nodes: {"force": [n_motions, d] (N/m in 2D, N in 3D), "displacement": [n_motions,
    d] (m)}; zero in the components a condition does not hold, and the force zero once
    it is released. Rigid impactors follow the motions: their force on the body and the
    displacement of their centre."""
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
        w = window(m.box)
        held = (m.mask & m.active(t_start)).astype(dtype)
        count = jnp.maximum(jnp.sum(m.mask.astype(dtype)), 1.0)
        force = [jnp.zeros((), dtype)] * dim
        for row, c in enumerate(m.components):
            a_held = m.held_acceleration(row, state, sim.dt).astype(dtype)
            force[c] = volume * jnp.sum(held * rho * (a_held - state.a[c][w]))
        forces.append(jnp.stack(force))
        displacements.append(
            jnp.stack([jnp.sum(jnp.where(m.mask, u[c][w], 0.0)) / count for c in range(dim)])
        )
    for i in range(len(sim.impactors)):  # then each rigid impactor's, its centre's
        forces.append(state.impactor_force[i].astype(dtype))
        displacements.append(state.impactor_displacement[i].astype(dtype))
    return dict(force=jnp.stack(forces), displacement=jnp.stack(displacements))


def hold_static(motions, material, u, t):
    """(u with the held dofs at their displacement conditions' values U(t), the mask of
    the free dofs [d, *grid]: material and not held) for an equilibrium at time t."""
    free = jnp.broadcast_to(material, u.shape).astype(u.dtype)
    free = _hold_each(motions, free, t, lambda m, row, c: jnp.zeros((), u.dtype))
    u = _hold_each(motions, u, t, lambda m, row, c: m.value(row, t))
    return jnp.where(material, u, 0.0), free > 0


def static_reactions(motions, volume, force, t) -> Array:
    """Per displacement condition, the force it exerts on the body at equilibrium: minus
    the internal and body forces on its held dofs (force: their density, [d, *grid]),
    [n_motions, d] (N/m in 2D)."""
    rows = []
    for m in motions:
        held = _held(m, t).astype(force.dtype)
        total = [jnp.zeros((), force.dtype)] * force.shape[0]
        for c in m.components:
            total[c] = -volume * jnp.sum(held * force[c][window(m.box)])
        rows.append(jnp.stack(total))
    return jnp.stack(rows)


def check_overlaps(motions, names=None) -> None:
    """Two conditions on the same component of a node are refused, naming both."""
    names = names or [m.name or f"motion[{i}]" for i, m in enumerate(motions)]
    for i, a in enumerate(motions):
        for j in range(i):
            b = motions[j]
            shared = set(a.components) & set(b.components)
            if not shared:
                continue
            shape = tuple(max(x[1], y[1]) for x, y in zip(a.box, b.box, strict=True))
            both = a.full_mask(shape) & b.full_mask(shape)
            if both.any():
                axes = ", ".join(AXES[c] for c in sorted(shared))
                raise SceneError(
                    f"{names[i]} and {names[j]} both hold component {axes} of {int(both.sum())} "
                    "node(s); give each node one condition per component (shrink a region, "
                    "or hold different components)."
                )
