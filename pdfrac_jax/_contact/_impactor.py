"""A rigid disc that strikes the body: penalty contact with every node it covers.

A node at x (its position plus u) inside the disc of centre c and radius R is pushed out
along n = (x - c)/|x - c| with the force density k delta n, delta = R - |x - c| > 0 the
penetration: the force is -grad of the energy sum_x V k delta^2 / 2, which enters E, and
the disc takes the opposite total force, so the momentum of body and disc is conserved.
The disc is free (a mass per unit thickness, moved by velocity Verlet with the body) or
moves at its velocity whatever the force (no mass), in which case the force's work on
the body is part of the external work.
"""

import math

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._lattice import Lattice


class RigidDisc(eqx.Module):
    """A rigid disc (in 2D a cylinder, per unit thickness) in penalty contact with the body.

    start: its centre at t = 0 (m), [d]; start_velocity: its velocity then (m/s), [d];
    radius (m); stiffness: k (N/m^4 in 2D: force density per metre of penetration); mass
    (kg/m in 2D), or None: the disc keeps its velocity whatever the force (a prescribed
    impact). name: the label of its row in the run file's reactions.
    """

    start: Float[Array, " dim"]
    start_velocity: Float[Array, " dim"]
    radius: Float[Array, ""]
    stiffness: Float[Array, ""]
    mass: Float[Array, ""] | None
    name: str = eqx.field(static=True, default="impactor")

    def __check_init__(self):
        if isinstance(self.radius, (int, float)) and not self.radius > 0:
            raise ValueError(f"RigidDisc(radius={self.radius!r}): give a positive radius (m).")

    def scaled(self, length, time, energy) -> "RigidDisc":
        """In units of length (m), time (s) and bond energy (J/m^2), as `BodyForce`: its
        force density k delta scales as b (L^2 / G), so k as L^3 / G, and its mass per
        unit thickness as the density times an area, L / (G T0^2)."""
        mass = None if self.mass is None else self.mass * length / (energy * time**2)
        return RigidDisc(
            self.start / length,
            self.start_velocity * time / length,
            self.radius / length,
            self.stiffness * length**3 / energy,
            mass,
            name=self.name,
        )

    def penetration(self, lattice: Lattice, u, displacement):
        """(delta [*grid], the outward unit vector n [d, *grid]) at each material node,
        the disc's centre moved by `displacement` [d] from its start."""
        column = (-1,) + (1,) * lattice.dim
        # (X - start) + (u - displacement): differences of small numbers first, so that a
        # float32 run resolves the gap as finely as u (not 0.06 m's 4e-9 m steps).
        at_rest = lattice.positions(u.dtype) - self.start.reshape(column).astype(u.dtype)
        offset = at_rest + (u - displacement.reshape(column).astype(u.dtype))
        squared = sum(offset[c] * offset[c] for c in range(lattice.dim))
        # Where the distance is 0 the direction is arbitrary: a tiny floor keeps it finite
        # (and its gradient), the force there being k R along an offset of 0 = none.
        distance = jnp.sqrt(jnp.maximum(squared, jnp.finfo(u.dtype).tiny))
        delta = jnp.where(lattice.material, jnp.maximum(self.radius - distance, 0.0), 0.0)
        return delta, offset / distance

    def contact(self, lattice: Lattice, u, displacement):
        """(force density on the body [d, *grid] (N/m^3), the total force on the body
        [d] (N/m in 2D), the contact energy (J/m in 2D)) with the disc's centre moved by
        `displacement` (m) from its start."""
        delta, n = self.penetration(lattice, u, displacement)
        k = self.stiffness.astype(u.dtype)
        force = k * delta * n
        volume = lattice.node_volume()
        total = volume * jnp.stack([jnp.sum(force[c]) for c in range(lattice.dim)])
        energy = 0.5 * volume * k * jnp.sum(delta * delta)
        return force, total, energy


def _accelerations(impactors, force):
    """Each disc's acceleration [n, d] from the force it exerts on the body (its own is
    the opposite); zero for a disc without mass."""
    return jnp.stack(
        [
            jnp.zeros_like(force[i]) if disc.mass is None else -force[i] / disc.mass
            for i, disc in enumerate(impactors)
        ]
    )


def contact_with_impactors(impactors, lattice, u, displacement):
    """(force density on the body [d, *grid], the force of each disc on the body [n, d],
    the contact energy) with the discs' centres moved by `displacement` [n, d]."""
    density, forces, energy = jnp.zeros_like(u), [], jnp.zeros((), u.dtype)
    for i, disc in enumerate(impactors):
        f, total, e = disc.contact(lattice, u, displacement[i])
        density, energy = density + f, energy + e
        forces.append(total)
    return density, jnp.stack(forces), energy


def strike(sim, state, u):
    """The discs' half of a step's drift and their contact at the body's u':
    (displacement', velocity at the half step, force density on the body, forces on it)."""
    dt = sim.dt
    accel = _accelerations(sim.impactors, state.impactor_force)
    half = state.impactor_velocity + 0.5 * dt * accel
    displacement = state.impactor_displacement + dt * half
    density, forces, _ = contact_with_impactors(sim.impactors, sim.lattice, u, displacement)
    return displacement, half, density, forces


def finish_strike(sim, old, new, displacement, half, forces):
    """The state after a step with the discs' displacement, velocity and force set, the
    work of the discs without mass (the force times their velocity, trapezoid) added to
    the pending external work."""
    velocity = half + 0.5 * sim.dt * _accelerations(sim.impactors, forces)
    pending = new.pending_external_work
    driven = [i for i, disc in enumerate(sim.impactors) if disc.mass is None]
    if sim.track_energy and driven:
        mean = 0.5 * (old.impactor_force + forces)
        work = sim.dt * sum(jnp.dot(mean[i], half[i]) for i in driven)
        pending = pending.at[(0,) * sim.lattice.dim].add(work.astype(pending.dtype))
    return eqx.tree_at(
        lambda s: (
            s.impactor_displacement,
            s.impactor_velocity,
            s.impactor_force,
            s.pending_external_work,
        ),
        new,
        (displacement, velocity, forces, pending),
    )


def impactor_start(sim, u):
    """(displacement, velocity, force on the body) of the discs at t = 0, and the force
    density of their contact there."""
    velocity = jnp.stack([disc.start_velocity.astype(u.dtype) for disc in sim.impactors])
    displacement = jnp.zeros_like(velocity)
    density, forces, _ = contact_with_impactors(sim.impactors, sim.lattice, u, displacement)
    return (displacement, velocity, forces), density


def impactor_energies(sim, state):
    """(kinetic energy of the discs with mass, contact energy) (J/m in 2D)."""
    kinetic = jnp.zeros((), state.u.dtype)
    for i, disc in enumerate(sim.impactors):
        if disc.mass is not None:
            kinetic = kinetic + 0.5 * disc.mass * jnp.sum(state.impactor_velocity[i] ** 2)
    lattice, displacement = sim.lattice, state.impactor_displacement
    _, _, energy = contact_with_impactors(sim.impactors, lattice, state.u, displacement)
    return kinetic, energy


def stability_limit(dt_limit, impactors, density):
    """The lattice's Verlet limit dt_limit (s) with the discs' contact springs: each adds
    at most k / rho to a node's omega^2, so the limit is 2 / sqrt((2 / dt_limit)^2 + k / rho)."""
    if not impactors:  # as given, to the bit
        return dt_limit
    stiffest = max(float(disc.stiffness) for disc in impactors)
    return 2.0 / math.sqrt((2.0 / dt_limit) ** 2 + stiffest / float(density))
