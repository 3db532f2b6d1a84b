"""Host-side geometry: material regions (rectangles, circles, unions, differences) and pre-cracks.

Lengths in metres. Shapes answer `contains(points)` for points of shape [..., d].
"""

import abc

import equinox as eqx
import numpy as np

from ._errors import SceneError


class AbstractShape(eqx.Module):
    @abc.abstractmethod
    def contains(self, points: np.ndarray) -> np.ndarray:
        """Boolean mask of the points (shape [..., d]) inside the shape (closed set)."""

    @property
    @abc.abstractmethod
    def dimension(self) -> int: ...

    @abc.abstractmethod
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounding box (lower, upper)."""


def _vector(name, value):
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 1 or arr.size not in (2, 3) or not np.all(np.isfinite(arr)):
        raise SceneError(f"{name} = {value!r} must be a finite point with 2 or 3 coordinates (m).")
    return tuple(float(x) for x in arr)


class Rectangle(AbstractShape):
    """Axis-aligned box lower <= x <= upper (2D rectangle or 3D box)."""

    lower: tuple[float, ...] = eqx.field(static=True)
    upper: tuple[float, ...] = eqx.field(static=True)

    def __init__(self, lower, upper):
        self.lower = _vector("rectangle.lower", lower)
        self.upper = _vector("rectangle.upper", upper)

    def __check_init__(self):
        if len(self.lower) != len(self.upper):
            raise SceneError(
                f"rectangle.lower {self.lower} and rectangle.upper {self.upper} "
                "differ in dimension."
            )
        if not all(hi > lo for lo, hi in zip(self.lower, self.upper, strict=True)):
            raise SceneError(
                f"rectangle.upper = {self.upper} must exceed rectangle.lower = {self.lower} "
                "in every coordinate; swap them or fix the extent."
            )

    @property
    def dimension(self):
        return len(self.lower)

    def contains(self, points):
        lo, hi = np.asarray(self.lower), np.asarray(self.upper)
        return np.all((points >= lo) & (points <= hi), axis=-1)

    def bounds(self):
        return np.asarray(self.lower), np.asarray(self.upper)


class Circle(AbstractShape):
    """Disk (2D) or ball (3D) |x - center| <= radius."""

    center: tuple[float, ...] = eqx.field(static=True)
    radius: float = eqx.field(static=True)

    def __init__(self, center, radius):
        self.center = _vector("circle.center", center)
        self.radius = float(radius)

    def __check_init__(self):
        if not self.radius > 0:
            raise SceneError(f"circle.radius = {self.radius!r} must be positive (m).")

    @property
    def dimension(self):
        return len(self.center)

    def contains(self, points):
        d = points - np.asarray(self.center)
        return np.sum(d * d, axis=-1) <= self.radius**2

    def bounds(self):
        c = np.asarray(self.center)
        return c - self.radius, c + self.radius


class ShapeUnion(AbstractShape):
    """Points in any of the shapes."""

    shapes: tuple[AbstractShape, ...]

    def __init__(self, *shapes):
        if not shapes:
            raise SceneError("a union needs at least one shape.")
        self.shapes = tuple(shapes)

    @property
    def dimension(self):
        return self.shapes[0].dimension

    def contains(self, points):
        return np.any([s.contains(points) for s in self.shapes], axis=0)

    def bounds(self):
        los, his = zip(*(s.bounds() for s in self.shapes), strict=True)
        return np.min(los, axis=0), np.max(his, axis=0)


class ShapeDifference(AbstractShape):
    """`base` minus `removed` (holes, slots)."""

    base: AbstractShape
    removed: AbstractShape

    @property
    def dimension(self):
        return self.base.dimension

    def contains(self, points):
        return self.base.contains(points) & ~self.removed.contains(points)

    def bounds(self):
        return self.base.bounds()


class Segment(eqx.Module):
    """A pre-crack: every bond whose segment crosses [start, end] is removed at t = 0 (2D)."""

    start: tuple[float, ...] = eqx.field(static=True)
    end: tuple[float, ...] = eqx.field(static=True)

    def __init__(self, start, end):
        self.start = _vector("precrack.start", start)
        self.end = _vector("precrack.end", end)

    def __check_init__(self):
        if len(self.start) != 2 or len(self.end) != 2:
            raise SceneError(
                f"precrack ({self.start} -> {self.end}): pre-cracks are 2D segments; "
                "give start and end as [x, y]."
            )
        if self.start == self.end:
            raise SceneError(f"precrack.start = precrack.end = {self.start}: the segment is empty.")

    def check_inside(self, shape: AbstractShape, tolerance: float, label: str = "precrack"):
        """Refuse a segment of the wrong dimension or with an end outside the shape's box."""
        lower, upper = shape.bounds()
        for end in (self.start, self.end):
            e = np.asarray(end)
            if e.size != shape.dimension:
                raise SceneError(f"{label} end {end} is not {shape.dimension}D.")
            if np.any(e < lower - tolerance) or np.any(e > upper + tolerance):
                raise SceneError(
                    f"{label} end {end} lies outside the body's box {tuple(lower)}.."
                    f"{tuple(upper)}; move it inside or onto the edge."
                )

    def crosses(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Whether the bonds p -> q (arrays [..., 2]) cross the segment (touching counts)."""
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
