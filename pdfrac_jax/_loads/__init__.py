"""Loads: body-force fields and their time functions (one class per file)."""

from ._base import AbstractTimeFunction as AbstractTimeFunction
from ._body_force import BodyForce as BodyForce
from ._body_force import body_force as body_force
from ._constant import ConstantInTime as ConstantInTime
from ._pulse import Pulse as Pulse
from ._ramp import Ramp as Ramp
from ._user import UserTimeFunction as UserTimeFunction
