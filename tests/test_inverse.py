"""Inverse calibration through the dynamics: a synthetic record made with the scene's own
parameters is fitted from a start 30% off."""

import pathlib

import pytest

import pdfrac_jax as pf
from pdfrac_jax.calibrate import InverseJob, run_inverse, with_factors, write_record

ROOT = pathlib.Path(__file__).resolve().parents[1]
POINTS = [[0.10, 0.09], [0.15, 0.05], [0.06, 0.02], [0.08, 0.05]]
NAMES = ("probe_u", "kinetic", "crack_extent")


def _setup():
    return pf.load_scene(str(ROOT / "calibration" / "inverse_plate.toml")).build()


def test_one_fit_step_lowers_the_loss_and_factors_reach_the_setup(tmp_path):
    setup = _setup()
    record = tmp_path / "record.h5"
    write_record(record, setup, NAMES, every=10, n_steps=40, probe_points=POINTS)
    result = run_inverse(setup, str(record), {"load": 1.3, "beta": 0.7}, steps=2)
    assert result["loss"][-1] < result["loss"][0]
    scaled = with_factors(setup, {"bond_energy": 2.0, "beta": 0.5, "load": 3.0})
    pot, base = scaled.simulation.model.potential, setup.simulation.model.potential
    assert float(pot.C / base.C) == pytest.approx(2.0)
    assert float(pot.beta / base.beta) == pytest.approx(0.25)  # 1/2 from C, x 0.5
    assert float(
        scaled.simulation.loads[0].field.max() / setup.simulation.loads[0].field.max()
    ) == pytest.approx(3.0)


def test_inverse_job_errors_are_one_line():
    with pytest.raises(pf.SceneError, match=r"inverse.start = 'stiffness' is not one of"):
        InverseJob.from_dict(
            {"inverse": {"scene": "small", "record": "r.h5", "start": {"stiffness": 1.3}}}
        )
    with pytest.raises(pf.SceneError, match=r"inverse.start.load = -1 must be a positive factor"):
        InverseJob.from_dict(
            {"inverse": {"scene": "small", "record": "r.h5", "start": {"load": -1}}}
        )


@pytest.mark.slow
def test_synthetic_record_is_recovered_within_one_percent_from_thirty_percent_off(tmp_path):
    setup = _setup()
    record = tmp_path / "record.h5"
    write_record(record, setup, NAMES, every=10, n_steps=200, probe_points=POINTS)
    start = {"bond_energy": 1.3, "beta": 0.7, "load": 1.3}
    result = run_inverse(setup, str(record), start, steps=25)
    for name, value in result["factors"].items():
        assert value == pytest.approx(1.0, abs=0.01), (name, value)
