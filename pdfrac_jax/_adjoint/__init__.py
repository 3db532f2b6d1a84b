"""How `observe` differentiates a run: the reversible adjoint (steps run backwards)."""

from ._drift import reversal_error as reversal_error
from ._reversible import ReversibleAdjoint as ReversibleAdjoint
from ._reversible import check_reversible as check_reversible
from ._reversible import reversible_observe as reversible_observe
