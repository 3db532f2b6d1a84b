"""Contact between nodes that are not bonded (`PenaltyContact`)."""

from ._penalty import PenaltyContact as PenaltyContact
