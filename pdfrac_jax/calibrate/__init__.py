"""Calibration: the continuum closed forms, what the lattice really has, and the fit.

- closed forms (seed sections 5, 6): `bond_energy_for`, `bond_stiffness_for`,
  `continuum_fracture_energy`, `continuum_shear_modulus`, `shear_from_youngs`;
- lattice properties (autodiff of the lattice energy): `effective_properties`,
  `elasticity_tensor`, `lattice_fracture_energy`, `uniaxial_strength`, strengths and
  horizons; long-wave speeds `long_wave_speeds`, `lattice_elasticity_tensor`, `wave_speeds`;
- measured in a simulation: `measured_wave_speed`;
- the fit to the lattice (optax): `calibrate_lattice`, and jobs `CalibrationTarget`,
  `run_calibration` (what `pdfrac calibrate TARGET.toml` runs);
- inverse calibration through the dynamics: `write_record`, `read_record` (a `Record`;
  `observation_steps` at another dt),
  `with_factors`, `run_inverse`, and job files with an [inverse] table (`run_inverse_job`,
  also `pdfrac calibrate JOB.toml`); multi-start, the Gauss-Newton covariance
  `gauss_newton`, and what a record identifies: `loss_landscape`,
  `observable_sensitivity`.
"""

from .._closed_form import BOND_BASED_POISSON as BOND_BASED_POISSON
from .._closed_form import bond_energy_for as bond_energy_for
from .._closed_form import bond_stiffness_for as bond_stiffness_for
from .._closed_form import continuum_fracture_energy as continuum_fracture_energy
from .._closed_form import continuum_shear_modulus as continuum_shear_modulus
from .._closed_form import shear_from_youngs as shear_from_youngs
from .._stability import lattice_elasticity_tensor as lattice_elasticity_tensor
from .._stability import long_wave_speeds as long_wave_speeds
from .._stability import wave_speeds as wave_speeds
from ._fit import CalibrationError as CalibrationError
from ._fit import CalibrationResult as CalibrationResult
from ._fit import CalibrationTarget as CalibrationTarget
from ._fit import FitSpec as FitSpec
from ._fit import calibrate_lattice as calibrate_lattice
from ._fit import run_calibration as run_calibration
from ._gauss_newton import gauss_newton as gauss_newton
from ._identifiability import loss_landscape as loss_landscape
from ._identifiability import observable_sensitivity as observable_sensitivity
from ._inverse import run_inverse as run_inverse
from ._inverse import with_factors as with_factors
from ._inverse_job import InverseJob as InverseJob
from ._inverse_job import run_inverse_job as run_inverse_job
from ._lattice_properties import bond_break_energy as bond_break_energy
from ._lattice_properties import continuum_strength as continuum_strength
from ._lattice_properties import effective_properties as effective_properties
from ._lattice_properties import elasticity_tensor as elasticity_tensor
from ._lattice_properties import horizon_bound as horizon_bound
from ._lattice_properties import horizon_for_strength as horizon_for_strength
from ._lattice_properties import lattice_fracture_energy as lattice_fracture_energy
from ._lattice_properties import moduli_from_tensor as moduli_from_tensor
from ._lattice_properties import patch_lattice as patch_lattice
from ._lattice_properties import strength_factor as strength_factor
from ._lattice_properties import uniaxial_strength as uniaxial_strength
from ._record import Record as Record
from ._record import observation_steps as observation_steps
from ._record import read_record as read_record
from ._record import write_record as write_record
from ._wave_speed import measured_wave_speed as measured_wave_speed
