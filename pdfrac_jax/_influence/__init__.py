"""Influence functions J(s): one class per file, all behind `AbstractInfluence`."""

from ._base import AbstractInfluence as AbstractInfluence
from ._constant import ConstantInfluence as ConstantInfluence
from ._linear import LinearInfluence as LinearInfluence
from ._polynomial import PolynomialInfluence as PolynomialInfluence
from ._power import PowerInfluence as PowerInfluence
