"""From a scene's condition sections to the Simulation's conditions (host side)."""

import jax.numpy as jnp
import numpy as np

from .._conditions import (
    NoFailRegion,
    PrescribedMotion,
    boundary_measure,
    check_overlaps,
    traction_field,
)
from .._contact import PenaltyContact, RigidDisc
from .._loads import BodyForce
from ._condition_specs import motion_names, reaction_names
from ._specs import require


def region_nodes(region, points, material, path: str) -> np.ndarray:
    """The material nodes of a region, refused in one line when there are none."""
    inside = region.build().contains(points) & material
    require(
        bool(inside.any()),
        f"{path}.region covers no node of the body, so it would do nothing; move the "
        "region onto the material (a band at least grid.spacing thick) or remove it.",
    )
    return inside


def build_motions(specs, points, material, dtype) -> tuple[PrescribedMotion, ...]:
    """The [[motion]] conditions, overlapping ones refused naming both."""
    dim = points.shape[-1]
    motions, names = [], []
    for i, (spec, name) in enumerate(zip(specs, motion_names(specs), strict=True)):
        mask = region_nodes(spec.region, points, material, f"motion[{i}]")
        names.append(f"motion[{i}]" + (f" ({spec.name!r})" if spec.name else ""))
        motions.append(
            PrescribedMotion(
                spec.kind,
                spec.axes(dim),
                mask,
                jnp.asarray(spec.values(points, dim), dtype),
                spec.build_time_function(),
                jnp.asarray(np.inf if spec.release is None else spec.release, dtype),
                name=name,
            )
        )
    check_overlaps(motions, names)
    return tuple(motions)


def build_tractions(specs, points, material, spacing: float, dtype) -> list[BodyForce]:
    """The [[traction]] tables as body forces on the boundary nodes of their regions."""
    loads = []
    for i, spec in enumerate(specs):
        region = spec.region.build().contains(points) & material
        require(
            boundary_measure(material, region, spacing, spec.normal) > 0,
            f"traction[{i}].region holds no boundary of the body facing {spec.normal}, so "
            "the traction would do nothing; put the region over such an edge of the "
            "material (it loads the boundary inside it) or fix traction.normal.",
        )
        field = traction_field(material, region, spec.traction, spacing, spec.normal)
        loads.append(BodyForce(jnp.asarray(field, dtype), spec.build_time_function()))
    return loads


def build_no_fail(specs, points, material):
    """The union of the [[no_fail]] regions' nodes [*grid], or None without any."""
    if not specs:
        return None
    no_fail = np.zeros(material.shape, bool)
    for i, spec in enumerate(specs):
        no_fail |= region_nodes(spec.region, points, material, f"no_fail[{i}]")
    return NoFailRegion(no_fail)


def part_velocities(initial, points, material) -> np.ndarray:
    """v0 [d, *grid] of [[initial.parts]] (relative to the uniform initial.velocity, the
    frame's), zero elsewhere; overlapping parts refused."""
    dim = points.shape[-1]
    frame = np.zeros(dim) if initial.velocity is None else np.asarray(initial.velocity)
    v0 = np.zeros((dim,) + points.shape[:-1])
    taken = np.zeros(points.shape[:-1], bool)
    for i, part in enumerate(initial.parts):
        inside = region_nodes(part.region, points, material, f"initial.parts[{i}]")
        require(
            not (inside & taken).any(),
            f"initial.parts[{i}].region overlaps an earlier part on "
            f"{int((inside & taken).sum())} node(s); give each node one initial velocity.",
        )
        taken |= inside
        for c in range(dim):
            v0[c][inside] = part.velocity[c] - frame[c]
    return v0


def build_impactors(specs, motion_specs, points, material, model, dt_limit, dtype):
    """The [[impactor]] discs (`RigidDisc`); a disc that already covers a node of the
    body at t = 0 is refused (it would start with a jump of force)."""
    dim = points.shape[-1]
    names = reaction_names(motion_specs, specs)[len(motion_specs) :]
    # the lattice's largest stiffness rho omega_max^2, of which each disc's is a fraction
    largest = float(model.density) * (2.0 / dt_limit) ** 2
    discs = []
    for i, spec in enumerate(specs):
        require(
            len(spec.center) == dim,
            f"impactor[{i}].center = {list(spec.center)} needs {dim} components (m).",
        )
        distance = np.linalg.norm(points[material] - np.asarray(spec.center), axis=-1)
        require(
            bool(distance.min() > spec.radius),
            f"impactor[{i}] covers {int((distance <= spec.radius).sum())} node(s) of the body "
            f"at t = 0 (nearest at {distance.min():.4g} m from its centre, radius "
            f"{spec.radius:.4g} m): move its centre away or shrink its radius.",
        )
        discs.append(
            RigidDisc(
                jnp.asarray(spec.center, dtype),
                jnp.asarray(spec.velocity, dtype),
                jnp.asarray(spec.radius, dtype),
                jnp.asarray(spec.stiffness * largest, dtype),
                None if spec.mass is None else jnp.asarray(spec.mass, dtype),
                name=names[i],
            )
        )
    return tuple(discs)


def build_contact(spec, spacing: float, dtype) -> PenaltyContact | None:
    """The [contact] penalty (`PenaltyContact`), or None without the table."""
    if spec is None:
        return None
    radius = spacing if spec.radius is None else spec.radius
    return PenaltyContact(jnp.asarray(radius, dtype), jnp.asarray(spec.stiffness, dtype))
