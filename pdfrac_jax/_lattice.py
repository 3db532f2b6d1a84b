"""Uniform-grid bond lattice: stencil offsets, node masks, and shift-based bond <-> node maps.

Bond arrays have shape [n_offsets, *grid]: entry (k, i) is the bond from node i to
node i + offsets[k]. Only half of the stencil is stored (the first nonzero integer
component of each offset is positive); the reverse bond is the same bond. Neighbour
values are read by slicing a zero-padded copy of a node field, and a bond's value
reaches its far end node by slicing a padded copy of the bond array (no gather or
scatter anywhere).
"""

import itertools
import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jax import lax
from jaxtyping import Array, Bool, Float

from ._errors import SceneError
from ._geometry import AbstractCrack, AbstractShape


def half_offsets(ratio: float, dim: int) -> tuple[tuple[int, ...], ...]:
    """Integer offsets o with 0 < |o| < ratio and first nonzero component positive.

    `ratio` = eps/h. Offsets with |o| within 1e-9 of ratio are excluded (J(1) = 0 for
    the standard influence functions, and the seed's ball H_eps is open).
    """
    reach = math.ceil(ratio)
    result = []
    for o in itertools.product(range(-reach, reach + 1), repeat=dim):
        n2 = sum(c * c for c in o)
        if n2 == 0 or math.sqrt(n2) >= ratio - 1e-9:
            continue
        first = next(c for c in o if c != 0)
        if first > 0:
            result.append(o)
    return tuple(result)


def halo_width(offsets) -> int:
    """Largest |component| of the stencil: the zero halo a padded node field needs."""
    return max(max(abs(c) for c in o) for o in offsets)


def ball_volume(dim: int) -> float:
    """omega_d, the volume of the unit ball (pi in 2D, 4 pi / 3 in 3D)."""
    return math.pi ** (dim / 2) / math.gamma(dim / 2 + 1)


class Lattice(eqx.Module):
    """Nodes x_i = origin + (i + 1/2) h of a uniform grid, their material mask, and the bonds.

    spacing h and horizon eps in metres. `intact0` marks bonds that exist at t = 0:
    both ends in the material and not crossing a pre-crack.
    """

    shape: tuple[int, ...] = eqx.field(static=True)
    offsets: tuple[tuple[int, ...], ...] = eqx.field(static=True)
    halo: int = eqx.field(static=True)
    origin: tuple[float, ...] = eqx.field(static=True)
    spacing: Float[Array, ""]
    horizon: Float[Array, ""]
    material: Bool[Array, "*grid"]
    intact0: Bool[Array, "bonds *grid"]
    # Inside `shard_map` (see `_sharding`), a lattice is one slab of the grid along its
    # first axis: `shape` is the slab's, and `pad` fills that axis's halo from the
    # neighbouring slabs (lax.ppermute over the mesh axis `shard_axis`) instead of zeros.
    shard_axis: str | None = eqx.field(static=True, default=None, kw_only=True)
    shard_count: int = eqx.field(static=True, default=1, kw_only=True)
    # Make the force's bond magnitudes once per bond at any stencil (`gathered_magnitudes`):
    # the reversible adjoint's passes (the default keeps them fused up to 12 half offsets).
    magnitudes_once: bool = eqx.field(static=True, default=False, kw_only=True)

    @property
    def dim(self) -> int:
        return len(self.shape)

    @property
    def n_nodes(self) -> int:
        return int(np.prod(self.shape))

    @property
    def unit_vectors(self) -> np.ndarray:
        """e_k = o_k / |o_k|, shape [n_offsets, d] (independent of h)."""
        o = np.asarray(self.offsets, dtype=np.float64)
        return o / np.linalg.norm(o, axis=1, keepdims=True)

    def stretch_components(self, k: int) -> list[int]:
        """The components of e_k that bond k's r and force terms take: in 3D the nonzero
        ones (XLA keeps 0 * x: a quarter of 3D m = 3's terms), in 2D all, so that its run
        files keep their bits (without the zeros a float32 run moved by rounding)."""
        return [c for c in range(self.dim) if self.dim == 2 or self.offsets[k][c] != 0]

    @property
    def offset_norms(self) -> np.ndarray:
        return np.linalg.norm(np.asarray(self.offsets, dtype=np.float64), axis=1)

    def bond_lengths(self) -> Float[Array, " bonds"]:
        return self.spacing * jnp.asarray(self.offset_norms, dtype=self.spacing.dtype)

    def node_volume(self) -> Float[Array, ""]:
        return self.spacing**self.dim

    def coordinates(self) -> list[np.ndarray]:
        h = float(self.spacing)
        return [o + (np.arange(n) + 0.5) * h for o, n in zip(self.origin, self.shape, strict=True)]

    def positions(self, dtype) -> Float[Array, "dim *grid"]:
        """The nodes' reference positions (m) [d, *grid], traceable (the spacing may be)."""
        axes = [
            o + (jnp.arange(n, dtype=dtype) + 0.5) * self.spacing.astype(dtype)
            for o, n in zip(self.origin, self.shape, strict=True)
        ]
        return jnp.stack(jnp.meshgrid(*axes, indexing="ij"))

    def node_points(self) -> np.ndarray:
        """Node coordinates [*grid, d] (m)."""
        return np.stack(np.meshgrid(*self.coordinates(), indexing="ij"), axis=-1)

    # ---- shift machinery -------------------------------------------------------------
    # Node fields live on the grid; the stepper also works on the *extended domain*, the
    # grid plus a zero halo of width `halo`, where every bond that ends on the grid starts
    # (bond state there is False/zero). Windows index an array padded by `pad` (default
    # `halo`) and cover the grid grown by `margin` on each side, shifted by `offset`.
    def pad(self, x: Array, width: int | None = None, fill=0) -> Array:
        """Halo of `width` (default `halo`) filled with `fill` around the trailing grid axes."""
        width = self.halo if width is None else width
        lead = x.ndim - self.dim
        if self.shard_axis is None:
            widths = [(0, 0)] * lead + [(width, width)] * self.dim
            return jnp.pad(x, widths, constant_values=fill)
        widths = [(0, 0)] * (lead + 1) + [(width, width)] * (self.dim - 1)
        x = jnp.pad(x, widths, constant_values=fill)
        return self._exchange_halo(x, lead, width, fill)

    def _exchange_halo(self, x: Array, axis: int, width: int, fill) -> Array:
        """x grown by `width` along `axis` on both sides with the neighbouring slabs'
        edge values (`fill` beyond the first and last slab): one ppermute each way."""
        n = self.shard_count
        if x.shape[axis] < width:
            raise ValueError(
                f"a slab of {x.shape[axis]} nodes is thinner than the halo of {width} it must "
                "send; use fewer devices along x."
            )
        low = lax.slice_in_dim(x, 0, width, axis=axis)
        high = lax.slice_in_dim(x, x.shape[axis] - width, x.shape[axis], axis=axis)
        # Slab i's high edge is slab i+1's low halo, and its low edge slab i-1's high halo;
        # the first and last slabs receive nothing (zeros) from ppermute.
        from_below = lax.ppermute(high, self.shard_axis, [(i, i + 1) for i in range(n - 1)])
        from_above = lax.ppermute(low, self.shard_axis, [(i + 1, i) for i in range(n - 1)])
        if fill != 0:
            index = lax.axis_index(self.shard_axis)
            from_below = jnp.where(index == 0, jnp.asarray(fill, x.dtype), from_below)
            from_above = jnp.where(index == n - 1, jnp.asarray(fill, x.dtype), from_above)
        return jnp.concatenate([from_below, x, from_above], axis=axis)

    def window(self, offset, lead: int, pad: int | None = None, margin: int = 0) -> tuple:
        start = (self.halo if pad is None else pad) - margin
        return (slice(None),) * lead + tuple(
            slice(start + o, start + o + n + 2 * margin)
            for o, n in zip(offset, self.shape, strict=True)
        )

    def neighbour(self, padded: Array, k: int) -> Array:
        """Values at i + offsets[k] from a padded node field (zero outside the grid)."""
        return padded[self.window(self.offsets[k], padded.ndim - self.dim)]

    def interior(self, extended: Array) -> Array:
        """The grid part of an array on the extended domain."""
        return extended[self.window((0,) * self.dim, extended.ndim - self.dim)]

    def incoming(self, bond_values: Array, k: int, fill: float = 0.0) -> Array:
        """At each node j, the value of bond k that ends there: bond_values[..., j - offsets[k]]
        (`fill` where j - offsets[k] is off the grid). `bond_values` on the grid are read
        from a padded copy; on the extended domain by a slice. No scatter either way."""
        lead = bond_values.ndim - self.dim
        extended = bond_values.shape[lead:] != self.shape
        padded = bond_values if extended else self.pad(bond_values, fill=fill)
        return padded[self.window(tuple(-c for c in self.offsets[k]), lead)]

    def to_nodes(self, bond_values, reverse_values=None, reduce: str = "add") -> Array:
        """Collect half-bond values at both end nodes.

        bond_values[k] (shape [..., *grid]) goes to node i, and reverse_values[k]
        (default: the same values) to node i + offsets[k]. reduce is "add" or "max".
        """
        if reverse_values is None:
            reverse_values = bond_values
        if reduce not in ("add", "max"):
            raise ValueError(f"reduce = {reduce!r}; use 'add' or 'max'.")
        combine = jnp.add if reduce == "add" else jnp.maximum
        fill = 0.0 if reduce == "add" else -jnp.inf
        total = None
        for k, (fwd, rev) in enumerate(zip(bond_values, reverse_values, strict=True)):
            both = combine(fwd, self.incoming(rev, k, fill))
            total = both if total is None else combine(total, both)
        return total

    def bonds_in_body(self, *, extended: bool = False) -> list[Array]:
        """Per offset: both ends of the bond in the material; on the grid, or on the
        extended domain (grid + halo, as `bond_r(..., extended=True)` lays bonds out)."""
        p = self.halo
        pad, margin = (2 * p, p) if extended else (p, 0)
        padded = self.pad(self.material, pad, fill=False)
        start = padded[self.window((0,) * self.dim, 0, pad, margin)]
        return [start & padded[self.window(o, 0, pad, margin)] for o in self.offsets]

    # ---- construction ---------------------------------------------------------------
    @classmethod
    def create(
        cls,
        material,
        spacing,
        horizon,
        *,
        origin: tuple[float, ...] | None = None,
        precracks: tuple[AbstractCrack, ...] = (),
        intact0=None,
        dtype=jnp.float32,
    ) -> "Lattice":
        """The one factory: a lattice on the grid of the boolean node mask `material`.

        Arguments:
            material: node mask, shape = the grid (NumPy or JAX, boolean).
            spacing, horizon: h and eps (m); floats or arrays of `dtype`.
            origin: the grid's lower corner (m); nodes sit at origin + (i + 1/2) h.
            precracks: cracks (segments in 2D, planar polygons or discs in 3D) whose
                crossing bonds are removed at t = 0.
            intact0: the t = 0 bond mask [n_offsets, *grid], when already known (the
                nondimensional form keeps the original's); otherwise both ends in the
                material and crossing no pre-crack.
            dtype: floating dtype of h and eps (and so of every field on the lattice).

        Returns:
            The Lattice. Raises SceneError for h <= 0, eps <= h or an empty mask.
        """
        h, eps = float(spacing), float(horizon)
        if not h > 0:
            raise SceneError(f"grid.spacing = {spacing!r} must be positive (m).")
        if not eps > h:
            raise SceneError(
                f"grid.horizon = {horizon!r} m must exceed grid.spacing = {spacing!r} m, or no "
                "bond exists; the seed's simulations use horizon = 3 * spacing."
            )
        mask = np.asarray(material, dtype=bool)
        if not mask.any():
            raise SceneError(
                "the body contains no grid node; check its extent against grid.spacing."
            )
        shape = mask.shape
        origin = (0.0,) * mask.ndim if origin is None else tuple(float(x) for x in origin)
        offsets = half_offsets(eps / h, mask.ndim)
        halo = halo_width(offsets)
        if intact0 is None:
            intact0 = _bonds_at_rest(mask, offsets, halo, origin, h, precracks)
        elif tuple(np.shape(intact0)) != (len(offsets),) + shape:
            raise ValueError(
                f"intact0 has shape {np.shape(intact0)}; this stencil needs "
                f"{(len(offsets),) + shape}."
            )
        return cls(
            shape=shape,
            offsets=offsets,
            halo=halo,
            origin=origin,
            spacing=jnp.asarray(spacing, dtype=dtype),
            horizon=jnp.asarray(horizon, dtype=dtype),
            material=jnp.asarray(material),
            intact0=jnp.asarray(intact0),
        )

    def scaled(self, length) -> "Lattice":
        """The same lattice with lengths measured in units of `length` (m)."""
        return Lattice.create(
            self.material,
            self.spacing / length,
            self.horizon / length,
            origin=tuple(o / length for o in self.origin),
            intact0=self.intact0,
            dtype=self.spacing.dtype,
        )


def _grid_points(origin, shape, h) -> np.ndarray:
    axes = [lo + (np.arange(n) + 0.5) * h for lo, n in zip(origin, shape, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)


def _bonds_at_rest(material, offsets, halo, origin, h, precracks) -> np.ndarray:
    """Bonds with both ends in the material that cross no pre-crack."""
    shape = material.shape
    points = _grid_points(origin, shape, h) if precracks else None
    padded = np.pad(material, halo)
    intact0 = np.empty((len(offsets),) + shape, dtype=bool)
    for k, o in enumerate(offsets):
        window = tuple(slice(halo + c, halo + c + n) for c, n in zip(o, shape, strict=True))
        intact0[k] = material & padded[window]
        for crack in precracks:
            far = points + h * np.asarray(o, dtype=np.float64)
            intact0[k] &= ~crack.crosses(points, far)
    return intact0


def grid_shape(body: AbstractShape, spacing: float) -> tuple[int, ...]:
    """Nodes per axis of the grid covering the body's bounding box at spacing h (m)."""
    lower, upper = body.bounds()
    return tuple(
        max(1, int(round((hi - lo) / spacing))) for lo, hi in zip(lower, upper, strict=True)
    )


def build_lattice(
    body: AbstractShape,
    spacing: float,
    horizon: float,
    precracks: tuple[AbstractCrack, ...] = (),
    dtype=jnp.float32,
) -> Lattice:
    """The grid covering the body's bounding box, its material mask and t = 0 bond mask.

    Arguments:
        body: the material region (a shape).
        spacing, horizon: h and eps (m).
        precracks: cracks (segments in 2D, planar polygons or discs in 3D) whose
            crossing bonds are removed at t = 0.
        dtype: floating dtype of the lattice.

    Returns:
        The Lattice (see `Lattice.create`). Raises SceneError for bad h, eps, an empty
        body or a pre-crack outside the body's box.
    """
    h = float(spacing)
    if not h > 0:
        raise SceneError(f"grid.spacing = {spacing!r} must be positive (m).")
    lower, _ = body.bounds()
    shape = grid_shape(body, h)
    origin = tuple(float(x) for x in lower)
    material = body.contains(_grid_points(origin, shape, h))
    for crack in precracks:
        crack.check_inside(body, h)
    return Lattice.create(
        material, spacing, horizon, origin=origin, precracks=precracks, dtype=dtype
    )
