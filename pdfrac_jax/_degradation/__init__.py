"""Degradation laws: one class per file, all behind `AbstractDegradation`."""

from ._base import AbstractDegradation as AbstractDegradation
from ._base import smooth_cutoff as smooth_cutoff
from ._instant_break import InstantBreak as InstantBreak
from ._max_strain import MaxStrainDegradation as MaxStrainDegradation
from ._none import NoDegradation as NoDegradation
from ._time_integrated import TimeIntegratedDegradation as TimeIntegratedDegradation
