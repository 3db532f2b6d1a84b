"""Inverse calibration through the dynamics: a synthetic record made with the scene's own
parameters is fitted from a start 30% off."""

import logging
import pathlib

import jax
import numpy as np
import pytest

import pdfrac_jax as pf
from pdfrac_jax.calibrate import InverseJob, gauss_newton, run_inverse, with_factors, write_record

ROOT = pathlib.Path(__file__).resolve().parents[1]
POINTS = [[0.10, 0.09], [0.15, 0.05], [0.06, 0.02], [0.08, 0.05]]
NAMES = ("probe_u", "kinetic", "crack_extent")


def _setup():
    return pf.load_scene(str(ROOT / "calibration" / "inverse_plate.toml")).build()


def _gradient_fit(setup, record, start, **options):
    """`run_inverse` with its gradient iterations alone (no Gauss-Newton, no covariance)."""
    return run_inverse(setup, record, start, gauss_newton_steps=0, covariance=False, **options)


@pytest.fixture(scope="module")
def short_record(tmp_path_factory):
    """The plate and a noise-free record of its first 40 steps (made once)."""
    setup = _setup()
    record = tmp_path_factory.mktemp("record") / "record.h5"
    write_record(record, setup, NAMES, every=10, n_steps=40, probe_points=POINTS)
    return setup, record


@pytest.mark.slow  # 80 s on 2 cores: a record and two fit steps compiled
def test_one_fit_step_lowers_the_loss(short_record):
    setup, record = short_record
    result = _gradient_fit(setup, record, {"load": 1.3, "beta": 0.7}, steps=2)
    assert result["loss"][-1] < result["loss"][0]


def test_factors_reach_the_setup():
    setup = _setup()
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
    result = run_inverse(setup, record, start, steps=25)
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
    # the correlations need no misfit: a noise-free record's truth has the same ones
    exact = gauss_newton(np.zeros(50), A, ["a", "b", "c"])
    np.testing.assert_allclose(exact["correlation"], gn["correlation"], rtol=1e-10)
    assert np.all(exact["std"] == 0)
    # a valley: two parameters that only enter through their sum
    valley = np.stack([A[:, 0], A[:, 0], A[:, 2]], axis=1)
    gn = gauss_newton(r, valley, ["load", "stiffness", "c"])
    assert gn["condition"] > 1e12
    weakest = gn["eigenvectors"][:, 0]
    np.testing.assert_allclose(np.abs(weakest), [2**-0.5, 2**-0.5, 0.0], atol=1e-8)


@pytest.mark.slow  # verification: a whole job with its Gauss-Newton steps (40-90 s on 2 cores)
def test_fit_reports_the_gauss_newton_spread(tmp_path):
    setup = _setup()
    record = tmp_path / "record.h5"
    write_record(record, setup, NAMES, every=10, n_steps=40, probe_points=POINTS, noise=0.01)
    result = run_inverse(setup, record, {"load": 1.02, "beta": 0.98}, steps=3)
    gn = result["gauss_newton"]
    assert gn["names"] == ["beta", "load"]
    assert np.all(gn["std"] > 0) and np.all(gn["std"] < 0.1)
    assert result["loss"][-1] <= min(result["loss"][:3])


@pytest.mark.slow  # verification: a record and a fit at two time steps (40-90 s on 2 cores)
def test_a_record_at_half_the_time_step_is_fitted_at_the_same_times(tmp_path):
    from pdfrac_jax.calibrate import loss_landscape, observation_steps, read_record

    setup = _setup()
    fine = pf.load_scene(str(ROOT / "calibration" / "inverse_plate.toml"))
    dt = float(setup.simulation.dt)
    data = fine.to_dict()
    data["time"]["dt"] = dt / 2
    fine_setup = type(fine).from_dict(data).build()
    record = tmp_path / "fine.h5"
    write_record(record, fine_setup, NAMES, every=20, n_steps=80, probe_points=POINTS)
    assert read_record(record).dt == pytest.approx(dt / 2, rel=1e-12)
    assert observation_steps(read_record(record), dt) == (10, 40)
    # the same motion at twice the step: the misfit is Verlet's O(dt^2) difference
    same, off = loss_landscape(setup, record, {"load": [1.0, np.exp(0.05)]})
    assert same < 1e-4
    assert off > 1e-3
    data["time"]["dt"] = dt / 1.5
    odd = type(fine).from_dict(data).build()
    write_record(record, odd, NAMES, every=2, n_steps=12, probe_points=POINTS)
    with pytest.raises(pf.SceneError, match=r"falls? between the fitting scene's steps"):
        observation_steps(read_record(record), dt)
    with pytest.raises(pf.SceneError, match=r"falls? between the fitting scene's steps"):
        loss_landscape(setup, record, {"load": [1.0]})


@pytest.mark.slow  # verification tier (54 s of the default run)
def test_multi_start_keeps_the_start_with_the_lowest_loss(short_record, caplog):
    setup, record = short_record
    jax.clear_caches()  # an earlier test of the same worker may have compiled the same step
    with caplog.at_level(logging.WARNING, logger="jax"), jax.log_compiles(True):
        result = _gradient_fit(
            setup,
            record,
            {"load": 1.6, "beta": 0.6},
            starts=[{"load": 1.05, "beta": 1.0}, {"load": 0.5, "beta": 1.2}],
            start_steps=1,
            steps=2,
        )
    # One compile of the optimizer's step for every start and iteration (L-BFGS's
    # weakly typed start state once compiled it a second time: 15 s here).
    compiled = [r for r in caplog.records if "compilation of jit(_fit_step)" in r.getMessage()]
    assert len(compiled) == 1
    losses = result["start_losses"]
    assert len(losses) == 3 and result["start_index"] == int(np.argmin(losses))
    assert len(result["loss"]) == 2  # the kept start's history
    assert result["loss"][-1] <= min(losses) * (1 + 1e-9)


def test_inverse_job_starts_and_overrides_are_checked():
    base = {"scene": "small", "record": "r.h5", "start": {"load": 1.3}}
    with pytest.raises(pf.SceneError, match=r"inverse.starts\[0\] names \['beta'\]"):
        InverseJob.from_dict({"inverse": base | {"starts": [{"beta": 0.7}]}})
    with pytest.raises(pf.SceneError, match=r"inverse.overrides = 3 must be a table"):
        InverseJob.from_dict({"inverse": base | {"overrides": 3}})
    with pytest.raises(pf.SceneError, match=r"start_steps = 5 must lie in \[1, steps = 2\]"):
        InverseJob.from_dict(
            {"inverse": base | {"steps": 2, "start_steps": 5, "starts": [{"load": 1.1}]}}
        )
    with pytest.raises(pf.SceneError, match=r"inverse.steps = 0 must be >= 1 \(or 0 with"):
        InverseJob.from_dict({"inverse": base | {"steps": 0, "gauss_newton_steps": 0}})


@pytest.mark.slow  # verification: batched landscapes, per-observable fits (40-90 s on 2 cores)
def test_loss_landscape_is_the_fit_loss_and_sensitivities_add_up(short_record):
    from pdfrac_jax.calibrate import loss_landscape, observable_sensitivity

    setup, record = short_record
    losses = loss_landscape(
        setup, record, {"load": [1.0, 1.1, 0.9], "beta": [1.0, 1.0, 1.2]}, batch=2
    )
    assert losses[0] < 1e-20 and losses[1] > 1e-4 and losses[2] > 1e-4
    result = _gradient_fit(setup, record, {"load": 1.1, "beta": 1.0}, steps=1)
    assert losses[1] == pytest.approx(result["loss"][0], rel=1e-9)
    factors = {"load": 1.0, "beta": 1.0, "bond_energy": 1.0}
    table = observable_sensitivity(setup, record, factors)
    assert set(table) == set(NAMES) | {"all"}
    for name in factors:
        total = np.sqrt(sum(table[k]["sensitivity"][name] ** 2 for k in NAMES))
        assert table["all"]["sensitivity"][name] == pytest.approx(total, rel=1e-10)
    # before bonds fail, C at a fixed stiffness only reaches the potential's curvature
    probe = table["probe_u"]["sensitivity"]
    assert probe["bond_energy"] < 0.1 * probe["beta"]


@pytest.mark.slow  # verification: two fits compiled apart (40-90 s on 2 cores)
def test_a_window_is_the_fit_of_the_record_cut_at_its_steps(short_record, tmp_path):
    setup, record = short_record
    start = {"load": 1.1, "beta": 0.95}
    result = run_inverse(
        setup, record, start, steps=0, gauss_newton_steps=1, windows=(20,), window_steps=2
    )
    (part,) = result["windows"]
    assert part["n_steps"] == 20 and part["loss"][-1] < 1e-2 * part["loss"][0]
    assert result["loss"][-1] < 1e-6  # the whole record after the window's fit
    cut = tmp_path / "cut.h5"
    write_record(cut, setup, NAMES, every=10, n_steps=20, probe_points=POINTS)
    alone = run_inverse(setup, cut, start, steps=0, gauss_newton_steps=1)
    assert alone["loss"][0] == pytest.approx(part["loss"][0], rel=1e-9)
    with pytest.raises(pf.SceneError, match=r"inverse.windows: 25 steps must be a multiple"):
        run_inverse(setup, record, start, steps=0, gauss_newton_steps=1, windows=(25,))
    with pytest.raises(pf.SceneError, match=r"inverse.windows = \[30, 20\] must increase"):
        run_inverse(setup, record, start, steps=0, gauss_newton_steps=1, windows=(30, 20))
    base = {"scene": "small", "record": "r.h5", "start": {"load": 1.3}}
    with pytest.raises(pf.SceneError, match=r"inverse.windows = \[20, 10\] must be increasing"):
        InverseJob.from_dict({"inverse": base | {"windows": [20, 10]}})


def test_a_start_past_the_stability_limit_is_refused_before_any_run(short_record):
    setup, record = short_record
    edge = (setup.dt_limit / float(setup.simulation.dt)) ** 2  # beta scales the stiffness
    with pytest.raises(pf.SceneError, match=r"inverse.starts\[0\].beta = .* puts the stability"):
        run_inverse(setup, record, {"beta": 1.0}, starts=[{"beta": 1.01 * edge}], steps=2)
