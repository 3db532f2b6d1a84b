"""Boundary and region conditions: prescribed motion with its reactions, no-fail regions
and tractions (one idea per file)."""

from ._motion import AXES as AXES
from ._motion import KINDS as KINDS
from ._motion import PrescribedMotion as PrescribedMotion
from ._motion import add_reaction_work as add_reaction_work
from ._motion import check_overlaps as check_overlaps
from ._motion import hold_positions as hold_positions
from ._motion import hold_start as hold_start
from ._motion import hold_static as hold_static
from ._motion import hold_velocities as hold_velocities
from ._motion import reactions as reactions
from ._motion import static_reactions as static_reactions
from ._no_fail import NoFailRegion as NoFailRegion
from ._no_fail import hold_bonds as hold_bonds
from ._no_fail import hold_bonds_on_box as hold_bonds_on_box
from ._no_fail import protected_bonds as protected_bonds
from ._traction import NORMALS as NORMALS
from ._traction import boundary_measure as boundary_measure
from ._traction import exposed_faces as exposed_faces
from ._traction import traction_field as traction_field
