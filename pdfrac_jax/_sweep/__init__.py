"""Parameter sweeps: members of one scene run as vmapped batches with one compile."""

from ._members import Sweep as Sweep
from ._read import SweepData as SweepData
from ._read import read_sweep as read_sweep
from ._run import SweepSolution as SweepSolution
from ._run import solve_sweep as solve_sweep
from ._vary import parse_vary as parse_vary
