"""Tractions: a force per unit area (N/m^2) on the body's boundary within a region, spread
over the boundary nodes so that the total force does not depend on the spacing.

A boundary node is a material node with a grid neighbour (+-x, +-y, +-z) outside the
material or off the grid; each such exposed face carries h^(d-1) of boundary. The
traction t on a node with n exposed faces becomes the body force b = t n h^(d-1) / h^d
= t n / h, so sum_x b V = t (n_faces h^(d-1)) = t x (boundary measure): the length (2D,
per unit thickness: N/m) of a grid-aligned edge exactly at every h. On a slanted or
curved boundary the measure is that of the grid's staircase (up to sqrt(2) x the true
length at 45 degrees): give such tractions as body forces, or align the edge.
"""

import numpy as np


def exposed_faces(material: np.ndarray) -> np.ndarray:
    """Per node, the number of its 2 d grid neighbours outside the material (or off
    the grid); zero off the material."""
    material = np.asarray(material, dtype=bool)
    padded = np.pad(material, 1)
    count = np.zeros(material.shape, dtype=np.int32)
    for axis in range(material.ndim):
        for shift in (-1, 1):
            window = tuple(
                slice(1 + (shift if a == axis else 0), 1 + (shift if a == axis else 0) + n)
                for a, n in enumerate(material.shape)
            )
            count += ~padded[window]
    return np.where(material, count, 0)


def traction_field(material, region: np.ndarray, traction, spacing: float) -> np.ndarray:
    """The body-force field [d, *grid] (N/m^3) of a traction vector (N/m^2) on the
    boundary nodes inside `region` (host booleans [*grid])."""
    faces = exposed_faces(material) * np.asarray(region, dtype=bool)
    per_node = faces / float(spacing)
    return np.stack([float(t) * per_node for t in traction])


def boundary_measure(material, region, spacing: float) -> float:
    """The boundary measure inside `region` that a traction there loads (m in 2D, m^2
    in 3D): exposed faces x h^(d-1)."""
    material = np.asarray(material, dtype=bool)
    faces = exposed_faces(material) * np.asarray(region, dtype=bool)
    return float(faces.sum()) * float(spacing) ** (material.ndim - 1)
