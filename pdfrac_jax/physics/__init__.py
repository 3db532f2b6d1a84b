"""The model's discrete operators, for scripts that work below `solve`.

Bond values (`bond_r`, `bond_gamma`), the kernel and weights, forces and energies,
node fields (damage, W, Z), the stencil (`half_offsets`, `ball_volume`), the
linearised dynamics (`dispersion_matrix`, `max_frequency`, `silling_askari_time_step`),
the smooth cutoff of the gradual laws, the kinetic energy and the in-jit finite check.
The conditions' pieces: `protected_bonds` (no-fail), `exposed_faces` (where a
traction acts), `reactions` (what prescribed motion exerts). All in SI units; see each
docstring.
"""

from .._conditions import exposed_faces as exposed_faces
from .._conditions import protected_bonds as protected_bonds
from .._conditions import reactions as reactions
from .._degradation import smooth_cutoff as smooth_cutoff
from .._energies import kinetic_energy as kinetic_energy
from .._lattice import ball_volume as ball_volume
from .._lattice import half_offsets as half_offsets
from .._model import bond_gamma as bond_gamma
from .._model import bond_r as bond_r
from .._model import elastic_energy as elastic_energy
from .._model import failure_and_process_zone as failure_and_process_zone
from .._model import force_density as force_density
from .._model import kernel as kernel
from .._model import node_damage as node_damage
from .._model import pair_energy_weight as pair_energy_weight
from .._model import strain_concentration as strain_concentration
from .._model import strain_energy_density as strain_energy_density
from .._stability import dispersion_matrix as dispersion_matrix
from .._stability import max_frequency as max_frequency
from .._stability import silling_askari_time_step as silling_askari_time_step
from .._stepper import check_finite as check_finite
