"""Material regions: boxes (rectangles in 2D), balls (discs in 2D), cylinders, their unions
and differences. Lengths in metres; a shape answers `contains(points)` for points [..., d].
"""

import abc

import equinox as eqx
import numpy as np

from .._errors import SceneError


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


def finite_point(name, value):
    """`value` as a tuple of 2 or 3 finite floats (m); else SceneError naming `name`."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 1 or arr.size not in (2, 3) or not np.all(np.isfinite(arr)):
        raise SceneError(f"{name} = {value!r} must be a finite point with 2 or 3 coordinates (m).")
    return tuple(float(x) for x in arr)


def unit_vector(name, value):
    """`value` (a nonzero 2- or 3-vector) scaled to length 1."""
    v = np.asarray(finite_point(name, value))
    norm = float(np.linalg.norm(v))
    if not norm > 0:
        raise SceneError(f"{name} = {list(value)!r} is the zero vector; give a direction.")
    return tuple(float(x) for x in v / norm)


class Rectangle(AbstractShape):
    """Axis-aligned box lower <= x <= upper (2D rectangle or 3D box)."""

    lower: tuple[float, ...] = eqx.field(static=True)
    upper: tuple[float, ...] = eqx.field(static=True)

    def __init__(self, lower, upper):
        self.lower = finite_point("rectangle.lower", lower)
        self.upper = finite_point("rectangle.upper", upper)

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
        self.center = finite_point("circle.center", center)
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


class Cylinder(AbstractShape):
    """A solid circular cylinder (3D) of `radius` and `length` about the line through
    `center` along `axis` (any direction; its length is ignored), its mid-plane at `center`."""

    center: tuple[float, ...] = eqx.field(static=True)
    axis: tuple[float, ...] = eqx.field(static=True)
    radius: float = eqx.field(static=True)
    length: float = eqx.field(static=True)

    def __init__(self, center, axis, radius, length):
        self.center = finite_point("cylinder.center", center)
        self.axis = unit_vector("cylinder.axis", axis)
        self.radius = float(radius)
        self.length = float(length)

    def __check_init__(self):
        if len(self.center) != 3 or len(self.axis) != 3:
            raise SceneError(
                f"cylinder (center {list(self.center)}, axis {list(self.axis)}): a cylinder is "
                "3D; give center and axis as [x, y, z] (in 2D a cylinder's section is a "
                "rectangle)."
            )
        for name in ("radius", "length"):
            if not getattr(self, name) > 0:
                raise SceneError(f"cylinder.{name} = {getattr(self, name)!r} must be positive (m).")

    @property
    def dimension(self):
        return 3

    def contains(self, points):
        d = points - np.asarray(self.center)
        along = d @ np.asarray(self.axis)
        across = d - along[..., None] * np.asarray(self.axis)
        return (np.abs(along) <= self.length / 2) & (
            np.sum(across * across, axis=-1) <= self.radius**2
        )

    def bounds(self):
        a = np.abs(np.asarray(self.axis))
        reach = self.length / 2 * a + self.radius * np.sqrt(np.clip(1 - a * a, 0, 1))
        return np.asarray(self.center) - reach, np.asarray(self.center) + reach


class ShapeUnion(AbstractShape):
    """Points in any of the shapes."""

    shapes: tuple[AbstractShape, ...]

    def __init__(self, *shapes):
        if not shapes:
            raise SceneError("a union needs at least one shape.")
        self.shapes = tuple(shapes)

    def __check_init__(self):
        check_same_dimension("union", self.shapes)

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

    def __check_init__(self):
        check_same_dimension("difference", (self.base, self.removed))

    @property
    def dimension(self):
        return self.base.dimension

    def contains(self, points):
        return self.base.contains(points) & ~self.removed.contains(points)

    def bounds(self):
        return self.base.bounds()


def check_same_dimension(what: str, shapes) -> None:
    dims = [s.dimension for s in shapes]
    if len(set(dims)) > 1:
        raise SceneError(
            f"a {what} of shapes of dimensions {dims}: every part of a body or region has "
            "the body's dimension; give each 2 or each 3 coordinates."
        )
