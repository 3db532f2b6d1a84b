"""The seed's two section-9 runs end to end (slow: about a minute on 2 cores)."""

import numpy as np
import pytest

import pdfrac_jax as pf

pytestmark = pytest.mark.slow


def _run(name):
    scene = pf.load_scene(name)
    data = scene.to_dict()
    data["output"] = {"every": 10e-6, "fields": ["damage"]}
    scene = pf.Scene.from_dict(data)
    sol = pf.run_scene(scene)
    sim = scene.build().simulation
    x, y = sim.lattice.coordinates()
    hist = pf.analysis.crack_history(
        sol.fields["damage"], sol.field_times["damage"], x, y, start_x=0.24
    )
    e = sol.energies
    return hist, np.max(np.abs(e["residual"])) / e["external_work"][-1], e


def test_straight_crack_at_02e9():
    hist, residual, e = _run("paper_straight")
    assert hist.branching_time is None
    tips = hist.tips[-1]
    assert len(tips) == 1 and abs(tips[0, 1] - 0.24) < 0.005 and tips[0, 0] > 0.7
    assert residual < 5e-3
    # Griffith: the failure energy is Gc times the grown length, up to the lattice's Gc error.
    ratio = pf.analysis.griffith_ratio(e["failure"][-1], 135.0, hist.length[-1])
    assert 0.85 < ratio < 1.05


def test_branching_crack_at_03e9():
    hist, residual, _ = _run("paper_branching")
    assert hist.branching_time is not None and 300e-6 < hist.branching_time < 600e-6
    assert 0.35 < hist.branching_point[0] < 0.6
    assert len(hist.tips[-1]) == 2
    assert residual < 5e-3
