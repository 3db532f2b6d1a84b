"""Analysis of runs: reading a run file, crack read-outs, and the seed's section-9 figures."""

from .._adjoint import reversal_error as reversal_error
from .._runfile import RunData as RunData
from .._runfile import read_run as read_run
from ._cracks import CRACK_THRESHOLD as CRACK_THRESHOLD
from ._cracks import CrackHistory as CrackHistory
from ._cracks import CrackPath as CrackPath
from ._cracks import crack_angle as crack_angle
from ._cracks import crack_branches_at as crack_branches_at
from ._cracks import crack_history as crack_history
from ._cracks import crack_length as crack_length
from ._cracks import crack_tips as crack_tips
from ._cracks import energy_density_peak as energy_density_peak
from ._cracks import griffith_ratio as griffith_ratio
from ._cracks import local_slope as local_slope
from ._cracks import trace_crack_paths as trace_crack_paths
from ._cracks_3d import CrackHistory3D as CrackHistory3D
from ._cracks_3d import crack_history_3d as crack_history_3d
from ._cracks_3d import crack_normal_axis as crack_normal_axis
from ._figures import analyse as analyse
from ._figures import summary_lines as summary_lines
from ._figures import write_figures as write_figures
from ._figures_3d import analyse_3d as analyse_3d
from ._figures_3d import parse_slice as parse_slice
from ._waves import rayleigh_speed as rayleigh_speed
