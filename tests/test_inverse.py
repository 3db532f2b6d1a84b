"""Inverse calibration through the dynamics: a synthetic record made with the scene's own
parameters is fitted from a start 30% off."""

import pathlib

import numpy as np
import pytest

import pdfrac_jax as pf
from pdfrac_jax.calibrate import InverseJob, gauss_newton, run_inverse, with_factors, write_record

ROOT = pathlib.Path(__file__).resolve().parents[1]
POINTS = [[0.10, 0.09], [0.15, 0.05], [0.06, 0.02], [0.08, 0.05]]
NAMES = ("probe_u", "kinetic", "crack_extent")


def _setup():
    return pf.load_scene(str(ROOT / "calibration" / "inverse_plate.toml")).build()


def test_one_fit_step_lowers_the_loss_and_factors_reach_the_setup(tmp_path):
    setup = _setup()
    record = tmp_path / "record.h5"
    write_record(record, setup, NAMES, every=10, n_steps=40, probe_points=POINTS)
    result = run_inverse(
        setup,
        str(record),
        {"load": 1.3, "beta": 0.7},
        steps=2,
        gauss_newton_steps=0,
        covariance=False,
    )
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


def test_gauss_newton_covariance_of_a_linear_fit():
    # r = A theta - b: the covariance is sigma^2 (A^T A)^-1 with sigma^2 = |r|^2 / (N - p)
    rng = np.random.default_rng(4)
    A = rng.standard_normal((50, 3))
    r = rng.standard_normal(50) * 0.1
    gn = gauss_newton(r, A, ["a", "b", "c"])
    expected = (r @ r / 47) * np.linalg.inv(A.T @ A)
    np.testing.assert_allclose(gn["covariance"], expected, rtol=1e-10)
    np.testing.assert_allclose(np.diag(gn["correlation"]), 1.0)
    # a valley: two parameters that only enter through their sum
    valley = np.stack([A[:, 0], A[:, 0], A[:, 2]], axis=1)
    gn = gauss_newton(r, valley, ["load", "stiffness", "c"])
    assert gn["condition"] > 1e12
    weakest = gn["eigenvectors"][:, 0]
    np.testing.assert_allclose(np.abs(weakest), [2**-0.5, 2**-0.5, 0.0], atol=1e-8)


def test_fit_reports_the_gauss_newton_spread(tmp_path):
    setup = _setup()
    record = tmp_path / "record.h5"
    write_record(record, setup, NAMES, every=10, n_steps=40, probe_points=POINTS, noise=0.01)
    result = run_inverse(setup, str(record), {"load": 1.02, "beta": 0.98}, steps=3)
    gn = result["gauss_newton"]
    assert gn["names"] == ["beta", "load"]
    assert np.all(gn["std"] > 0) and np.all(gn["std"] < 0.1)
    assert result["loss"][-1] <= min(result["loss"][:3])
