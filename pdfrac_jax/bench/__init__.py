"""`pdfrac bench`: time the full step on paper-like plates, against a plain NumPy baseline.

For each grid (nodes ~30 k, 115 k = the paper's 480 x 240, 460 k; eps = 3 h) and each
precision: compile time, median ms per full step (force + Verlet + instant breaking +
energy sums, no saves, steady state), M bond-updates/s (unordered bonds x steps / s),
bytes per node (state; state + static), the cost of one saved frame (u, damage, W, Z and
energies, to host), the process's peak RSS, and the same step in plain NumPy (kept here
as the baseline) with the ratio and the largest force difference between the two.
"""

from ._gradient import bench_gradient as bench_gradient
from ._memory import bench_memory as bench_memory
from ._paper_run import bench_paper_run as bench_paper_run
from ._scale import bench_scale as bench_scale
from ._stencil import bench_bond_counts as bench_bond_counts
from ._stencil import bench_stencil as bench_stencil
from ._step import GRIDS as GRIDS
from ._step import NumpyStepper as NumpyStepper
from ._step import bench as bench
from ._step import bench_chunks as bench_chunks
from ._step import measure_step as measure_step
from ._step import paper_like_scene as paper_like_scene
from ._step import precision_ratio as precision_ratio
from ._sweep import bench_sweep as bench_sweep
