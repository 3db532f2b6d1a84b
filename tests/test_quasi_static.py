"""Quasi-static scenes (time.scheme = "quasi_static"): the notched bar of the built-in
`tension_static` scene pulled in load steps writes its load-displacement curve, energies
and fields to a run file that resumes bit for bit and that `pdfrac figures` draws; the
curve rises linearly, peaks and parts with its unstable load step reported, the energy
balances to the trapezoid's error before the first break; bad scenes are refused in
one line before any build."""

import os
import pathlib
import signal
import subprocess
import sys

import numpy as np
import pytest
from helpers import assert_same_datasets

import pdfrac_jax as pf
from pdfrac_jax.analysis import summary_lines, write_figures

PULL = 20e-6  # m, the scene's grip displacement at time.end


def _scene(**time):
    """`tension_static` at twice its spacing (30 x 10 nodes), 10 load steps."""
    d = pf.load_scene("tension_static").to_dict()
    d["grid"] = {"spacing": 0.002, "horizon": 0.006}
    d["time"].update(load_steps=10, **time)
    return pf.Scene.from_dict(d)


@pytest.mark.slow  # verification tier (66 s of the default run)
def test_a_quasi_static_scene_writes_its_curve_resumes_and_is_drawn(tmp_path):
    setup = _scene().build()
    assert setup.load_times == tuple(np.linspace(0.0, 1.0, 11))
    whole = tmp_path / "whole.h5"
    record = pf.run_scene(setup, str(whole))
    run = pf.read_run(str(whole))
    assert run.scheme == "quasi_static" and run.completed
    np.testing.assert_array_equal(run.times, np.linspace(0.0, 1.0, 11))
    force = run.reactions["pulled"]["force"][:, 0]
    shift = run.reactions["pulled"]["displacement"][:, 0]
    np.testing.assert_array_equal(force, record.reactions[:, 1, 0])
    np.testing.assert_allclose(shift, PULL * run.times, rtol=1e-9, atol=1e-15)
    # equilibrium: the clamped grip takes the pulled grip's force
    held = run.reactions["fixed"]["force"][:, 0]
    np.testing.assert_allclose(held, -force, atol=1e-6 * force.max())
    assert run.fields["u"].shape == (11, 2, 30, 10) and run.fields["damage"].shape == (11, 30, 10)
    peak = int(np.argmax(force))
    assert 1 < peak < 10 and force[peak] > 1e5  # N/m
    # secant stiffness: linear at small loads, softening (the potential's own curvature
    # at the notch tip) to the peak
    secant = force[1:peak] / shift[1:peak]
    assert secant[1] > 0.99 * secant[0] and np.all(np.diff(secant) < 0)
    assert secant[-1] > 0.85 * secant[0]
    assert force[-1] < 1e-3 * force[peak]  # parted
    qs = run.quasi_static
    np.testing.assert_array_equal(qs["unstable"], record.unstable)
    first_break = int(np.argmax(qs["broken"] > 0))
    assert qs["broken"].sum() > 0 and qs["unstable"].any() and qs["converged"].all()
    assert not qs["unstable"][:first_break].any()
    e = run.energies
    assert np.all(e["kinetic"] == 0) and np.all(np.diff(e["external_work"]) >= 0)
    # the work is the trapezoid of a concave curve: below E by its error, O(load step^2)
    # (1.6e-3 of it here, 1.5e-4 at the scene's spacing and 20 load steps)
    work = e["external_work"][first_break - 1]
    assert np.all(e["residual"][1:first_break] > 0)
    assert work > 0 and e["residual"][first_break - 1] < 3e-3 * work
    # what the law released against Griffith's Gc over the ligament the crack cut
    ligament = 0.02 - 0.005
    assert 0.6 < e["damage"][-1] / (135.0 * ligament) < 1.2

    part = tmp_path / "part.h5"

    def interrupt_after_four(done, n, t):
        if done == 4:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(pf.RunInterrupted, match="after load time 4 of 11") as err:
        pf.quasi_static(setup, output=str(part), progress=interrupt_after_four)
    assert err.value.step == 4 and not pf.read_run(str(part)).completed
    with pytest.raises(pf.RunFileError, match="exists; pass --overwrite"):
        pf.quasi_static(setup, output=str(part))
    rest = pf.quasi_static(setup, output=str(part), resume=True)
    assert len(rest.times) == 7
    assert_same_datasets(whole, part)

    result = write_figures(str(whole), str(tmp_path / "figures"))
    assert {"load_displacement.png", "energies.png", "damage_peak.png"} <= set(result["written"])
    lines = summary_lines(result)
    assert lines[0].startswith("reaction pulled x: peak ") and "unstable at t = [" in lines[1]


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(time=dict(dt=1e-7)), "time.dt = 1e-07: a quasi-static scene takes no time steps"),
        (dict(time=dict(load_times=[0.5, 1.0])), "either load_steps .* or load_times"),
        (
            dict(time=dict(load_steps=None, load_times=[0.5, 0.2])),
            "time.load_times = \\[0.5, 0.2\\]",
        ),
        (dict(time=dict(scheme="quasistatic")), "Did you mean 'quasi_static'"),
        (dict(motion_kind="velocity"), "motion\\[1\\].kind = 'velocity': at equilibrium"),
        (dict(model=dict(degradation="time_integrated", failure_integral=1e-6)), "integrates"),
        (dict(output=dict(every=0.1)), "saves its fields at every load time"),
        (dict(contact={}), "not solved quasi-statically yet"),
    ],
)
def test_what_a_quasi_static_scene_cannot_hold_is_refused_in_one_line(change, message):
    d = pf.load_scene("tension_static").to_dict()
    for key, value in change.items():
        if key == "motion_kind":
            d["motion"][1]["kind"] = value
        elif isinstance(d.get(key), dict):
            d[key] = {**d[key], **value}
        else:
            d[key] = value
    d["time"] = {k: v for k, v in d["time"].items() if v is not None}
    with pytest.raises(pf.SceneError, match=message) as err:
        pf.Scene.from_dict(d)
    assert "\n" not in str(err.value)


def test_load_steps_belong_to_a_quasi_static_scene_and_solve_and_sweeps_refuse_one():
    d = pf.load_scene("small").to_dict()
    d["time"]["load_steps"] = 10
    with pytest.raises(pf.SceneError, match="time.load_steps is read only with scheme"):
        pf.Scene.from_dict(d)
    with pytest.raises(pf.SceneError, match="solve it with pdfrac_jax.quasi_static"):
        pf.solve(_scene().build())
    with pytest.raises(pf.SceneError, match="a sweep runs dynamic scenes"):
        pf.Sweep.from_scene(_scene(), {"material.fracture_energy": [100.0, 135.0]})


@pytest.mark.slow  # verification tier (23 s of the default run)
def test_info_gives_a_quasi_static_scene_its_load_times_and_cost():
    info = pf.describe(_scene(), timing_steps=1)
    assert info["load_times"] == tuple(np.linspace(0.0, 1.0, 11))
    assert info["newton_steps"] >= 1 and 0 < info["s_per_load_step"] < info["compile_s"]
    assert info["estimated_run_s"] > info["compile_s"] and "pieces" not in info


@pytest.mark.slow  # the job's synthetic record: about 3 minutes on 2 cores
def test_the_inverse_job_on_a_quasi_static_curve_recovers_its_synthetic_record(
    tmp_path, suite_cache_env
):
    script = pathlib.Path(__file__).parents[1] / "calibration" / "inverse_quasi_static.py"
    command = [sys.executable, str(script), "--out", str(tmp_path), "--records", "synthetic"]
    env = {**os.environ, **suite_cache_env}
    subprocess.run(command, check=True, env=env, capture_output=True, timeout=1200)
    report = (tmp_path / "inverse_quasi_static_report.txt").read_text()
    line = next(x for x in report.splitlines() if x.startswith("synthetic:"))
    assert "bond_energy 1.00000, beta 1.00000" in line, line
