"""pdfrac_jax: a differentiable JAX solver for dynamic brittle fracture (Lipton & Bhattacharya).

The top level holds what a research script uses: scenes and their build into a Setup,
`solve`, the stepper, and the components of the model. Public subpackages go deeper:
`pdfrac_jax.scene` (the TOML schema), `pdfrac_jax.physics` (the discrete operators),
`pdfrac_jax.calibrate`, `pdfrac_jax.analysis`, `pdfrac_jax.nondim`, `pdfrac_jax.bench`,
`pdfrac_jax.study` (what accuracy costs).
"""

from . import analysis as analysis
from . import calibrate as calibrate
from . import nondim as nondim
from . import physics as physics
from . import scene as scene
from . import study as study
from ._adjoint import ReversibleAdjoint as ReversibleAdjoint
from ._conditions import NoFailRegion as NoFailRegion
from ._conditions import PrescribedMotion as PrescribedMotion
from ._contact import PenaltyContact as PenaltyContact
from ._contact import RigidDisc as RigidDisc
from ._degradation import AbstractDegradation as AbstractDegradation
from ._degradation import InstantBreak as InstantBreak
from ._degradation import MaxStrainDegradation as MaxStrainDegradation
from ._degradation import NoDegradation as NoDegradation
from ._degradation import TimeIntegratedDegradation as TimeIntegratedDegradation
from ._driver import SaveAt as SaveAt
from ._driver import Setup as Setup
from ._driver import Solution as Solution
from ._driver import compute_frame as compute_frame
from ._driver import solve as solve
from ._energies import energies as energies
from ._errors import RunFileError as RunFileError
from ._errors import RunInterrupted as RunInterrupted
from ._errors import SceneError as SceneError
from ._errors import SimulationError as SimulationError
from ._fields import ENERGY_NAMES as ENERGY_NAMES
from ._fields import FIELDS as FIELDS
from ._fields import OutputField as OutputField
from ._geometry import AbstractCrack as AbstractCrack
from ._geometry import AbstractShape as AbstractShape
from ._geometry import Circle as Circle
from ._geometry import Cylinder as Cylinder
from ._geometry import DiscCrack as DiscCrack
from ._geometry import PolygonCrack as PolygonCrack
from ._geometry import Rectangle as Rectangle
from ._geometry import Segment as Segment
from ._geometry import ShapeDifference as ShapeDifference
from ._geometry import ShapeUnion as ShapeUnion
from ._influence import AbstractInfluence as AbstractInfluence
from ._influence import ConstantInfluence as ConstantInfluence
from ._influence import LinearInfluence as LinearInfluence
from ._influence import PolynomialInfluence as PolynomialInfluence
from ._influence import PowerInfluence as PowerInfluence
from ._initial import initial_state as initial_state
from ._jobs import describe as describe
from ._jobs import run_scene as run_scene
from ._lattice import Lattice as Lattice
from ._lattice import build_lattice as build_lattice
from ._loads import AbstractTimeFunction as AbstractTimeFunction
from ._loads import BodyForce as BodyForce
from ._loads import ConstantInTime as ConstantInTime
from ._loads import Pulse as Pulse
from ._loads import Ramp as Ramp
from ._loads import UserTimeFunction as UserTimeFunction
from ._model import Model as Model
from ._observe import AbstractObservable as AbstractObservable
from ._observe import CrackExtent as CrackExtent
from ._observe import DamageIntegral as DamageIntegral
from ._observe import Energy as Energy
from ._observe import Probe as Probe
from ._observe import Reaction as Reaction
from ._observe import observe as observe
from ._potential import AbstractPotential as AbstractPotential
from ._potential import ConvexConcavePotential as ConvexConcavePotential
from ._potential import ExponentialPotential as ExponentialPotential
from ._runfile import read_run as read_run
from ._stability import stable_time_step as stable_time_step
from ._state import State as State
from ._static import Equilibrium as Equilibrium
from ._static import QuasiStatic as QuasiStatic
from ._static import equilibrium as equilibrium
from ._static import quasi_static as quasi_static
from ._stepper import Simulation as Simulation
from ._stepper import advance as advance
from ._stepper import step as step
from ._sweep import Sweep as Sweep
from ._sweep import SweepData as SweepData
from ._sweep import SweepSolution as SweepSolution
from ._sweep import read_sweep as read_sweep
from ._sweep import solve_sweep as solve_sweep
from ._version import __version__ as __version__
from .scene import Scene as Scene
from .scene import load_scene as load_scene
