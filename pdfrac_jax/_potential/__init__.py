"""Bond potentials g(r): one class per file, all behind `AbstractPotential`."""

from ._base import AbstractPotential as AbstractPotential
from ._convex_concave import ConvexConcavePotential as ConvexConcavePotential
from ._exponential import ExponentialPotential as ExponentialPotential
