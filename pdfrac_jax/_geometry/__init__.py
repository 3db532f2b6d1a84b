"""Host-side geometry: material regions and pre-cracks (lengths in m)."""

from ._cracks import AbstractCrack as AbstractCrack
from ._cracks import DiscCrack as DiscCrack
from ._cracks import PolygonCrack as PolygonCrack
from ._cracks import Segment as Segment
from ._shapes import AbstractShape as AbstractShape
from ._shapes import Circle as Circle
from ._shapes import Cylinder as Cylinder
from ._shapes import Rectangle as Rectangle
from ._shapes import ShapeDifference as ShapeDifference
from ._shapes import ShapeUnion as ShapeUnion
