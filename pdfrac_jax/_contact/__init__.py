"""Contact: between nodes that are not bonded (`PenaltyContact`), and between the body
and rigid impactors (`RigidDisc`)."""

from ._impactor import RigidDisc as RigidDisc
from ._impactor import contact_with_impactors as contact_with_impactors
from ._impactor import finish_strike as finish_strike
from ._impactor import impactor_energies as impactor_energies
from ._impactor import impactor_start as impactor_start
from ._impactor import stability_limit as stability_limit
from ._impactor import strike as strike
from ._penalty import PenaltyContact as PenaltyContact
