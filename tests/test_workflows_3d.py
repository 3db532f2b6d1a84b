"""The workflows on a 3D scene: resume bit for bit, sweeps with one compile (their summary
in 3D terms), gradients through `observe` against central differences, the presets."""

import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import assert_same_datasets, sigint_at_frame, small_notched_block

import pdfrac_jax as pf


def _block(horizon_ratio=3.0, end=40e-6, **changes):
    """A notched 48 x 40 x 8 mm glass block pulled apart: bonds break within 40 us."""
    d = small_notched_block(0.008, horizon_ratio)
    d["time"]["end"] = end
    d["output"] = {"every": 8e-6, "fields": ["u", "damage"]}
    d.update(changes)
    return pf.Scene.from_dict(d)


@pytest.mark.slow  # verification tier (18 s of the default run)
def test_a_killed_3d_run_resumes_bit_for_bit(tmp_path):
    setup = _block(horizon_ratio=2.0).build()  # m = 2: quick to compile, three times
    whole = tmp_path / "whole.h5"
    pf.solve(setup, output=str(whole))
    part = tmp_path / "part.h5"
    with pytest.raises(pf.RunInterrupted):
        pf.solve(setup, output=str(part), on_frame=sigint_at_frame(3))
    sol = pf.solve(setup, output=str(part), resume=True)
    assert int(sol.state.step) == setup.n_steps
    assert_same_datasets(whole, part)


@pytest.mark.slow  # verification tier (18 s of the default run)
@pytest.mark.parametrize(
    "horizon_ratio",
    [2.0, 3.0],  # m = 2: the unrolled step; m = 3: the rows' vmap (~95 s)
    ids=["m = 2", "m = 3"],
)
def test_a_3d_sweep_is_its_members_and_reads_out_the_crack_area(tmp_path, horizon_ratio):
    scene = _block(horizon_ratio=horizon_ratio)
    sweep = pf.Sweep.from_scene(scene, {"load.0.force.1": [0.7e9, 0.84e9]})
    out = tmp_path / "sweep.h5"
    swept = pf.solve_sweep(sweep, output=str(out))
    assert swept.status == ["completed", "completed"]
    data = pf.read_sweep(str(out))
    assert data.z is not None and data.z.shape == (4,)
    alone = pf.solve(sweep.scenes[1].build())
    np.testing.assert_array_equal(data.field("u", 1), np.asarray(alone.fields["u"]))
    # The stronger pull breaks more: a larger grown area.
    area = data.summary["crack_area"]
    assert np.all(area > 0) and area[1] > area[0]
    ratio = data.summary["griffith_ratio"]
    assert np.all(np.isfinite(ratio) & (ratio > 0))
    if horizon_ratio == 3.0:  # the calibrated stencil: Griffith's F / (Gc A) near 1
        assert np.all(np.abs(ratio - 1) < 0.5)  # (m = 2 gives 1.7-2.2 on this coarse block)
    assert "crack_length" not in data.summary


def _load_gradient(setup, points, step=1e-5):
    """d/d(load factor) at 1 of probe u_y and the kinetic energy over 40 steps: by
    reverse mode through `observe` and by central differences (of `step`)."""
    probe = pf.Probe.at(setup.simulation.lattice, points, "u")

    def observed(factor):
        scaled = eqx.tree_at(
            lambda s: s.simulation.loads[0].field, setup, setup.simulation.loads[0].field * factor
        )
        obs = pf.observe(scaled, {"p": probe, "K": pf.Energy("kinetic")}, every=10, n_steps=40)
        return jnp.sum(obs["K"]) * 1e3 + jnp.sum(obs["p"][..., 1]) * 1e6

    central = (observed(1.0 + step) - observed(1.0 - step)) / (2 * step)
    return float(jax.grad(observed)(1.0)), float(central)


@pytest.mark.slow  # verification tier (41 s of the default run)
def test_gradient_through_a_3d_run_matches_central_differences():
    """Over 40 steps of a fracturing 3D block (m = 2: the unrolled step; the rows'
    gradient is the 2D tests' and `pytest -m slow`'s)."""
    setup = _block(horizon_ratio=2.0, precision="float64").build()
    grad, central = _load_gradient(setup, [[0.03, 0.03, 0.004], [0.02, 0.012, 0.002]])
    assert grad == pytest.approx(central, rel=1e-7)


@pytest.mark.slow  # reverse mode through the rows' scan in 3D compiles for ~50 s
@pytest.mark.parametrize(
    "m, offsets, step", [(3, 46, 1e-5), (5, 242, 1e-6)], ids=["m = 3", "m = 5, (a, b) rows"]
)
def test_gradient_through_a_3d_run_on_rows_matches_central_differences(m, offsets, step):
    """At m = 5 the rows are keyed by (a, b). There a bond breaks between the load
    factors 1 and 1 + 1e-5 (the forward difference jumps from 50.1 to 61.7), so the
    central difference takes 1e-6."""
    setup = _block(horizon_ratio=float(m), precision="float64").build()
    assert len(setup.simulation.lattice.offsets) == offsets
    grad, central = _load_gradient(setup, [[0.03, 0.03, 0.004]], step)
    assert grad == pytest.approx(central, rel=1e-7)


@pytest.mark.slow  # verification tier (22 s of the default run)
def test_the_presets_scale_a_3d_grid():
    default = _block().build()
    for preset, factor in (("fast", 2.0), ("accurate", 0.5)):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            setup = _block(preset=preset).build()
        assert caught or preset == "accurate"  # fast: the 6 mm bands hold 2 rows, not 3
        for w in caught:  # a load band's total moves with the rows it holds: in N in 3D
            assert "N/m" not in str(w.message) and " N (x " in str(w.message)
        lat = setup.simulation.lattice
        assert float(lat.spacing) == pytest.approx(
            factor * float(default.simulation.lattice.spacing)
        )
        assert lat.shape == tuple(round(n / factor) for n in default.simulation.lattice.shape)
        assert len(lat.offsets) == 46  # the same m = 3 stencil
