"""The driver: SaveAt (what is saved), Setup (what runs), solve (the entry point), Solution."""

from ._frames import compute_frame as compute_frame
from ._saveat import SaveAt as SaveAt
from ._setup import Setup as Setup
from ._solution import Solution as Solution
from ._solve import solve as solve
