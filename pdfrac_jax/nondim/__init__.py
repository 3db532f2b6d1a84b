"""The nondimensional form of a simulation (seed section 8) and back."""

from ._scaling import Scales as Scales
from ._scaling import state_to_dimensional as state_to_dimensional
from ._scaling import state_to_nondimensional as state_to_nondimensional
from ._scaling import to_dimensional as to_dimensional
from ._scaling import to_nondimensional as to_nondimensional
