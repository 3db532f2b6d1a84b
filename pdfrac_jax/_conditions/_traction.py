"""Tractions: a force per unit area (N/m^2) on the body's boundary within a region, spread
over the boundary nodes so that the total force does not depend on the spacing.

A node's face in direction n (+x, -x, +y, ...) is exposed when its grid neighbour that
way is outside the material or off the grid; each exposed face carries h^(d-1) of
boundary with outward normal n. The traction t on the faces of normal n becomes, on a
node with such a face, the body force b = t h^(d-1) / h^d = t / h, so sum_x b V = t x
(measure of the boundary facing n): the length (2D, per unit thickness: N/m) of a
grid-aligned edge exactly at every h. On a slanted or curved boundary the faces are
the grid's staircase (each facing direction counts its own projection), so a traction
given per direction there loads the projected length; give such loads as body forces.
"""

import numpy as np

NORMALS = ("+x", "-x", "+y", "-y", "+z", "-z")


def exposed_faces(material: np.ndarray, normal: str | None = None) -> np.ndarray:
    """Per node, the number of its grid neighbours outside the material (or off the
    grid) in the direction `normal` ("+x", "-y", ...; None: all 2 d directions); zero
    off the material."""
    material = np.asarray(material, dtype=bool)
    padded = np.pad(material, 1)
    count = np.zeros(material.shape, dtype=np.int32)
    for axis in range(material.ndim):
        for shift in (-1, 1):
            if normal is not None and normal != ("+" if shift > 0 else "-") + "xyz"[axis]:
                continue
            window = tuple(
                slice(1 + (shift if a == axis else 0), 1 + (shift if a == axis else 0) + n)
                for a, n in enumerate(material.shape)
            )
            count += ~padded[window]
    return np.where(material, count, 0)


def traction_field(material, region, traction, spacing: float, normal: str) -> np.ndarray:
    """The body-force field [d, *grid] (N/m^3) of a traction vector (N/m^2) on the
    boundary facing `normal` inside `region` (host booleans [*grid])."""
    faces = exposed_faces(material, normal) * np.asarray(region, dtype=bool)
    per_node = faces / float(spacing)
    return np.stack([float(t) * per_node for t in traction])


def boundary_measure(material, region, spacing: float, normal: str | None = None) -> float:
    """The measure of the boundary facing `normal` inside `region` (m in 2D, m^2 in
    3D): exposed faces x h^(d-1)."""
    material = np.asarray(material, dtype=bool)
    faces = exposed_faces(material, normal) * np.asarray(region, dtype=bool)
    return float(faces.sum()) * float(spacing) ** (material.ndim - 1)
