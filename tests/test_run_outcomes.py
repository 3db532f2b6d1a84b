"""Runs that used to end silently wrong: each now ends right or stops with one line."""

import math
import re

import numpy as np
import pytest
from bad_inputs import scene_dict

import pdfrac_jax as pf


def _run(changes, tmp_path=None, **kwargs):
    setup = pf.Scene.from_dict(scene_dict(changes)).build()
    output = None if tmp_path is None else str(tmp_path / "run.h5")
    return setup, pf.solve(setup, output=output, **kwargs)


@pytest.mark.parametrize("end", [0.4e-6, 1e-6])  # one and three steps
def test_runs_of_a_few_steps_raise_no_false_energy_alarm(end):
    setup, sol = _run({"time.end": end, "output.every": None})
    assert 1 <= setup.n_steps <= 3 and int(sol.state.step) == setup.n_steps
    e = sol.energies
    # The discrete balance is off by O(dt^2) here: all of the (tiny) energy scale.
    assert abs(e["residual"][-1]) > 0.05 * (e["kinetic"][-1] + e["elastic"][-1])


def test_saving_every_step_raises_no_false_energy_alarm():
    with pytest.warns(UserWarning, match="miss requested times"):
        setup, sol = _run({"output.every": 1e-12, "output.fields": ["damage"]})
    assert len(sol.times) == setup.n_steps + 1


def test_frames_land_on_the_requested_times(tmp_path):
    setup, _ = _run({"output.every": 10e-6, "time.end": 100e-6}, tmp_path)
    run = pf.read_run(str(tmp_path / "run.h5"))
    # float32 time = step x dt: exact to one float32 rounding.
    np.testing.assert_allclose(run.times, np.arange(11) * 10e-6, rtol=1e-6, atol=1e-12)
    assert math.isclose(setup.n_steps * setup.dt, 100e-6, rel_tol=1e-12)


def test_enormous_load_stops_on_non_finite_energy_with_step(tmp_path):
    with pytest.raises(pf.SimulationError, match=r"non-finite energy at step \d+ .*kinetic = inf"):
        _run({"load.0.force": [0.0, 1e30], "load.1.force": [0.0, -1e30]}, tmp_path)
    run = pf.read_run(str(tmp_path / "run.h5"))  # what was written before is kept
    assert not run.completed and run.status.startswith("stopped: non-finite energy")
    assert len(run.times) >= 1 and np.isfinite(run.energies["kinetic"]).all()


def test_cli_prints_no_nan_for_a_run_too_short_to_time(tmp_path, capsys):
    from pdfrac_jax.cli import main

    scene = tmp_path / "short.toml"
    scene.write_text(pf.Scene.from_dict(scene_dict({"time.end": 1e-6})).to_toml())
    assert main(["run", str(scene), "-o", str(tmp_path / "s.h5"), "--compile-cache", "off"]) == 0
    err = capsys.readouterr().err
    assert not re.search(r"\bnan\b", err) and "too few chunks for a steady ms/step" in err
