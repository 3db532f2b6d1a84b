"""Pre-cracks: a segment in 2D; a planar polygon (a rectangle among them) or a disc in 3D.

Every bond whose straight path crosses the crack is removed at t = 0. Touching counts:
a crack's edge on a bond, or a bond's end on the crack, cuts it; a bond lying in the
crack's line or plane does not. Lengths in metres.
"""

import abc

import equinox as eqx
import numpy as np

from .._errors import SceneError
from ._shapes import AbstractShape, finite_point, unit_vector

CRACKS_3D = (
    "in 3D a pre-crack is planar: a rectangle (lower and upper, equal in one coordinate), "
    "a polygon (vertices) or a disc (center, normal, radius)"
)


class AbstractCrack(eqx.Module):
    @property
    @abc.abstractmethod
    def dimension(self) -> int: ...

    @abc.abstractmethod
    def crosses(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Whether the bonds p -> q (arrays [..., d]) cross the crack."""

    @abc.abstractmethod
    def extreme_points(self) -> np.ndarray:
        """Points [k, d] whose bounding box is the crack's."""

    @abc.abstractmethod
    def sample_points(self, step: float) -> np.ndarray:
        """Points [k, d] on the crack about `step` apart (at most ~1e5 of them)."""

    def check_inside(self, shape: AbstractShape, tolerance: float, label: str = "precrack"):
        """Refuse a crack of the wrong dimension or reaching outside the shape's box."""
        if self.dimension != shape.dimension:
            hint = CRACKS_3D if shape.dimension == 3 else "in 2D give start and end as [x, y]"
            raise SceneError(f"{label} is {self.dimension}D in a {shape.dimension}D body; {hint}.")
        lower, upper = shape.bounds()
        for e in self.extreme_points():
            if np.any(e < lower - tolerance) or np.any(e > upper + tolerance):
                raise SceneError(
                    f"{label} reaches {[float(x) for x in e]}, outside the body's box "
                    f"{tuple(lower)}..{tuple(upper)}; move it inside or onto the edge."
                )


def _samples(length: float, step: float) -> int:
    # Capped: a spacing fuzzed to 1e-261 must not allocate.
    return min(320, max(2, int(np.ceil(min(length / step, 1e6))) + 1))


class Segment(AbstractCrack):
    """A 2D pre-crack from `start` to `end` (m)."""

    start: tuple[float, ...] = eqx.field(static=True)
    end: tuple[float, ...] = eqx.field(static=True)

    def __init__(self, start, end):
        self.start = finite_point("precrack.start", start)
        self.end = finite_point("precrack.end", end)

    def __check_init__(self):
        if len(self.start) != 2 or len(self.end) != 2:
            raise SceneError(
                f"precrack ({list(self.start)} -> {list(self.end)}): start and end make a 2D "
                f"segment; {CRACKS_3D}."
            )
        if self.start == self.end:
            raise SceneError(f"precrack.start = precrack.end = {self.start}: the segment is empty.")

    @property
    def dimension(self):
        return 2

    def extreme_points(self):
        return np.asarray([self.start, self.end])

    def sample_points(self, step):
        a, b = np.asarray(self.start), np.asarray(self.end)
        length = float(np.linalg.norm(b - a))
        n = min(100_000, max(2, int(np.ceil(min(length / step, 1e6))) + 1))
        return a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)

    def crosses(self, p, q):
        a, b = np.asarray(self.start), np.asarray(self.end)

        def orient(o, x, y):
            return (x[..., 0] - o[..., 0]) * (y[..., 1] - o[..., 1]) - (x[..., 1] - o[..., 1]) * (
                y[..., 0] - o[..., 0]
            )

        d1 = orient(a, b, p)
        d2 = orient(a, b, q)
        d3 = orient(p, q, np.broadcast_to(a, p.shape))
        d4 = orient(p, q, np.broadcast_to(b, p.shape))
        # Proper crossing; a segment end lying on the bond counts, a bond end on the crack line too.
        return (d1 * d2 <= 0) & (d3 * d4 <= 0) & ~((d1 == 0) & (d2 == 0))


class PlanarCrack(AbstractCrack):
    """A flat 3D crack: a region of the plane through `origin` with unit `normal`."""

    @property
    def dimension(self):
        return 3

    @property
    @abc.abstractmethod
    def origin(self) -> np.ndarray: ...

    @property
    @abc.abstractmethod
    def normal(self) -> np.ndarray: ...

    @abc.abstractmethod
    def covers(self, x: np.ndarray) -> np.ndarray:
        """Whether points x [..., 3] of the plane lie on the crack (closed set)."""

    def plane_axes(self) -> np.ndarray:
        """Two unit vectors [2, 3] spanning the plane, orthogonal to each other."""
        n = self.normal
        seed = np.eye(3)[int(np.argmin(np.abs(n)))]
        e1 = np.cross(n, seed)
        e1 /= np.linalg.norm(e1)
        return np.stack([e1, np.cross(n, e1)])

    def crosses(self, p, q):
        n, c = self.normal, self.origin
        d1 = (p - c) @ n
        d2 = (q - c) @ n
        straddles = (d1 * d2 <= 0) & ~((d1 == 0) & (d2 == 0))
        gap = np.where(straddles, d1 - d2, 1.0)
        t = np.where(straddles, d1 / gap, 0.0)
        hit = p + t[..., None] * (q - p)  # where the bond meets the plane
        return straddles & self.covers(hit)

    def sample_points(self, step):
        lo, hi = self._plane_box()
        axes = self.plane_axes()
        n = max(_samples(hi[0] - lo[0], step), _samples(hi[1] - lo[1], step))
        s, t = np.meshgrid(np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n))
        points = self.origin + s.reshape(-1, 1) * axes[0] + t.reshape(-1, 1) * axes[1]
        return points[self.covers(points)]

    def _plane_box(self):
        flat = (self.extreme_points() - self.origin) @ self.plane_axes().T
        return flat.min(axis=0), flat.max(axis=0)


class PolygonCrack(PlanarCrack):
    """A flat polygon with `vertices` [k >= 3, 3] (m) in order around it, in one plane;
    `PolygonCrack.rectangle(lower, upper)` is the axis-aligned rectangle between two
    corners that agree in one coordinate."""

    vertices: tuple[tuple[float, ...], ...] = eqx.field(static=True)

    def __init__(self, vertices):
        try:
            rows = [finite_point(f"precrack.vertices[{i}]", v) for i, v in enumerate(vertices)]
        except TypeError:
            raise SceneError(
                f"precrack.vertices = {vertices!r} must be a list of points."
            ) from None
        self.vertices = tuple(rows)

    def __check_init__(self):
        v = np.asarray(self.vertices)
        if v.ndim != 2 or v.shape[0] < 3 or v.shape[1] != 3:
            raise SceneError(
                f"precrack.vertices = {[list(x) for x in self.vertices]} must be 3 or more "
                "[x, y, z] points in order around the polygon."
            )
        area = float(np.linalg.norm(_newell(v))) / 2
        size = float(np.ptp(v, axis=0).max())
        if not area > 1e-12 * size**2:
            raise SceneError("precrack.vertices span no area (all on one line); fix the points.")
        off_plane = np.abs((v - v.mean(axis=0)) @ (_newell(v) / (2 * area)))
        if off_plane.max() > 1e-9 * size:
            raise SceneError(
                f"precrack.vertices are not in one plane (a vertex lies {off_plane.max():.3g} m "
                "off it); a pre-crack is flat: give coplanar points."
            )

    @classmethod
    def rectangle(cls, lower, upper) -> "PolygonCrack":
        lo = np.asarray(finite_point("precrack.lower", lower))
        hi = np.asarray(finite_point("precrack.upper", upper))
        if lo.size != 3 or hi.size != 3:
            raise SceneError(
                f"precrack.lower = {list(lower)} and upper = {list(upper)}: a rectangular "
                "pre-crack is 3D ([x, y, z] each); in 2D give start and end."
            )
        flat = np.flatnonzero(lo == hi)
        if flat.size != 1 or np.any(hi < lo):
            raise SceneError(
                f"precrack.lower = {list(lower)} and upper = {list(upper)}: a rectangular "
                "pre-crack has lower == upper in exactly one coordinate (its plane) and "
                "lower < upper in the other two."
            )
        a, b = (i for i in range(3) if i != flat[0])
        corners = []
        for sa, sb in ((0, 0), (1, 0), (1, 1), (0, 1)):
            c = lo.copy()
            c[a], c[b] = (lo, hi)[sa][a], (lo, hi)[sb][b]
            corners.append(c)
        return cls(corners)

    @property
    def origin(self):
        return np.mean(self.vertices, axis=0)

    @property
    def normal(self):
        n = _newell(np.asarray(self.vertices))
        return n / np.linalg.norm(n)

    def extreme_points(self):
        return np.asarray(self.vertices)

    def covers(self, x):
        axes = self.plane_axes()
        flat = (np.asarray(self.vertices) - self.origin) @ axes.T
        pts = (x - self.origin) @ axes.T
        u, v = pts[..., 0], pts[..., 1]
        inside = np.zeros(u.shape, bool)
        on_edge = np.zeros(u.shape, bool)
        tolerance = 1e-12 * float(np.ptp(flat, axis=0).max())
        for a, b in zip(flat, np.roll(flat, -1, axis=0), strict=True):
            spans = (a[1] > v) != (b[1] > v)
            with np.errstate(divide="ignore", invalid="ignore"):
                cut = a[0] + (v - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
            inside ^= spans & (u < cut)
            on_edge |= _distance_to_segment(u, v, a, b) <= tolerance
        return inside | on_edge


class DiscCrack(PlanarCrack):
    """A flat disc (a penny-shaped crack) of `radius` (m) about `center`, its plane normal
    to `normal`."""

    center: tuple[float, ...] = eqx.field(static=True)
    normal_vector: tuple[float, ...] = eqx.field(static=True)
    radius: float = eqx.field(static=True)

    def __init__(self, center, normal, radius):
        self.center = finite_point("precrack.center", center)
        self.normal_vector = unit_vector("precrack.normal", normal)
        self.radius = float(radius)

    def __check_init__(self):
        if len(self.center) != 3 or len(self.normal_vector) != 3:
            raise SceneError(
                "precrack: a disc pre-crack is 3D; give center and normal as [x, y, z]."
            )
        if not self.radius > 0:
            raise SceneError(f"precrack.radius = {self.radius!r} must be positive (m).")

    @property
    def origin(self):
        return np.asarray(self.center)

    @property
    def normal(self):
        return np.asarray(self.normal_vector)

    def extreme_points(self):
        a = np.abs(self.normal)
        reach = self.radius * np.sqrt(np.clip(1 - a * a, 0, 1))
        return np.stack([self.origin - reach, self.origin + reach])

    def _plane_box(self):
        return np.full(2, -self.radius), np.full(2, self.radius)

    def covers(self, x):
        d = x - self.origin
        return np.sum(d * d, axis=-1) <= self.radius**2 * (1 + 1e-12)


def _newell(v: np.ndarray) -> np.ndarray:
    """Twice the polygon's vector area (Newell's method): normal times 2 x area."""
    w = np.roll(v, -1, axis=0)
    return np.sum(np.cross(v, w), axis=0)


def _distance_to_segment(u, v, a, b):
    ab = b - a
    t = np.clip(((u - a[0]) * ab[0] + (v - a[1]) * ab[1]) / max(float(ab @ ab), 1e-300), 0, 1)
    return np.hypot(u - a[0] - t * ab[0], v - a[1] - t * ab[1])
