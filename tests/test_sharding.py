"""Beyond one device, on CPU: XLA's host platform split into 2 and 4 devices (in a child
process, since the device count is fixed when JAX starts). One grid split along x
(shard_map, halo exchange by ppermute) and sweep members split over a mesh must give
what one device gives."""

import json
import os
import pathlib
import subprocess
import sys

import pytest

CHILD = r"""
import json, sys
plan = json.loads(sys.argv[1])
import jax
jax.config.update("jax_enable_x64", True)
import numpy as np
import pdfrac_jax as pf
from pdfrac_jax.scene import load_scene
from helpers import small_notched_block

out = {"devices": jax.device_count()}


def same_state(sol, ref):
    return {f: bool(np.array_equal(np.asarray(getattr(sol.state, f)),
                                   np.asarray(getattr(ref.state, f))))
            for f in ("u", "v", "a", "intact")}


def broken(ref, setup):
    return int((~np.asarray(ref.state.intact)
                & np.asarray(setup.simulation.lattice.intact0)).sum())


for precision, counts in plan["grid"]:
    d = load_scene("small").to_dict()
    d["precision"] = precision
    d["time"]["end"] = 60e-6  # past the ramp: bonds break
    setup = pf.Scene.from_dict(d).build()
    ref = pf.solve(setup)
    for n in counts:
        sol = pf.solve(setup, devices=n)
        same = same_state(sol, ref)
        same["u frames"] = bool(np.array_equal(sol.fields["u"], ref.fields["u"]))
        scale = max(float(np.max(np.abs(v))) for v in ref.energies.values())
        rel = max(float(np.max(np.abs(sol.energies[k] - ref.energies[k]))) / scale
                  for k in ref.energies)
        derived = max(float(np.max(np.abs(sol.fields[k] - ref.fields[k])) /
                            max(1e-30, float(np.max(np.abs(ref.fields[k])))))
                      for k in ("damage", "W", "Z"))
        out[f"grid {precision} {n}"] = dict(same=same, energy_rel=rel, derived_rel=derived,
                                            broken=int((~np.asarray(ref.state.intact)).sum()))
if plan["wide"]:  # m = 5: the step on stacks of offsets, the other passes on rows
    d = load_scene("small").to_dict()
    d["precision"], d["grid"]["horizon"] = "float64", 5 * d["grid"]["spacing"]
    d["time"]["end"] = 60e-6
    setup = pf.Scene.from_dict(d).build()
    ref = pf.solve(setup)
    for n in plan["wide"]:
        sol = pf.solve(setup, devices=n)
        out[f"wide {n}"] = dict(same=same_state(sol, ref), broken=broken(ref, setup),
                                offsets=len(setup.simulation.lattice.offsets))
for thick in plan["block"]:  # 3D, split along x: m = 3 (46 half offsets), or m = 5 (242)
    # 12 nodes: the stacks' step; 4: the rows'; at m = 5 the rows keyed by (a, b)
    z = {"stacks": 0.024, "rows": 0.008, "rows ab": 0.016}[thick]
    d = small_notched_block(z, horizon_ratio=5.0 if thick == "rows ab" else 3.0)
    d["precision"], d["time"]["end"] = "float64", 40e-6
    setup = pf.Scene.from_dict(d).build()
    ref = pf.solve(setup)
    for n in plan["block"][thick]:
        sol = pf.solve(setup, devices=n)
        same = same_state(sol, ref)
        same["u frames"] = bool(np.array_equal(sol.fields["u"], ref.fields["u"]))
        out[f"block {thick} {n}"] = dict(same=same, broken=broken(ref, setup))
held = pf.Scene.from_toml("held_plate.toml").build()  # motions, traction, no-fail
ref = pf.solve(held)
for n in plan["held"]:
    sol = pf.solve(held, devices=n)
    out[f"held {n}"] = dict(
        same=same_state(sol, ref),
        reactions=max(float(np.max(np.abs(sol.reactions[k]["force"] - ref.reactions[k]["force"])
                                    / np.max(np.abs(ref.reactions[k]["force"]))))
                      for k in ref.reactions),
        broken=broken(ref, held),
    )
try:
    pf.solve(load_scene("small").build(), devices=3)
except pf.SceneError as exc:
    out["split 3"] = str(exc)
sweep = pf.Sweep.from_scene(load_scene("small"), {"load.0.force.1": [0.5e9, 0.55e9, 0.6e9]})
one = pf.solve_sweep(sweep)
for n in plan["sweep"]:
    sol = pf.solve_sweep(sweep, devices=n)
    out[f"sweep {n}"] = dict(
        u=bool(np.array_equal(sol.fields["u"], one.fields["u"])),
        status=sol.status, batches=sol.batches,
        energy=max(float(np.nanmax(np.abs(sol.energies[k] - one.energies[k])))
                   for k in one.energies),
    )
print("RESULT " + json.dumps(out))
"""


# Every split below runs under `pytest -m slow` (one child compiles each grid's programs
# for one device and for the split: ~90 s even for one float64 case at 2 devices); the
# default suite splits the small scene over 2 devices from the command line (the last
# test).
FULL = {
    "grid": [["float64", [2, 4]], ["float32", [2, 4]]],
    "held": [2, 4],
    "sweep": [2, 4],
    "wide": [2, 4],
    "block": {"rows": [2, 4], "stacks": [2, 4], "rows ab": [2]},  # m = 5: slabs of 2p at least
}


def _run_child(plan):
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4")
    out = subprocess.run(
        [sys.executable, "-c", CHILD, json.dumps(plan)],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
        cwd=pathlib.Path(__file__).parent,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    line = next(x for x in out.stdout.splitlines() if x.startswith("RESULT "))
    return json.loads(line[len("RESULT ") :])


@pytest.fixture(scope="module")
def full_result():
    return _run_child(FULL)


@pytest.mark.slow  # verification tier (the quick child of these four: 91 s of the default run)
@pytest.mark.parametrize("precision", ["float64", "float32"])
@pytest.mark.parametrize("n", [2, 4])
def test_grid_split_along_x_is_bit_identical(full_result, precision, n):
    assert full_result["devices"] == 4
    r = full_result[f"grid {precision} {n}"]
    assert r["broken"] > 100  # the run fractures: the bond state crosses the slabs too
    assert all(r["same"].values()), r["same"]
    # Energies (relative to the largest) and derived fields are sums over nodes and
    # bonds: they differ by the order of summation only.
    tol = 1e-12 if precision == "float64" else 2e-6
    assert r["energy_rel"] < tol
    assert r["derived_rel"] < (1e-12 if precision == "float64" else 1e-6)


@pytest.mark.slow  # verification tier
@pytest.mark.parametrize("n", [2, 4])
def test_held_pushed_plate_split_along_x_is_bit_identical(full_result, n):
    r = full_result[f"held {n}"]
    assert r["broken"] > 0 and all(r["same"].values()), r
    assert r["reactions"] < 2e-6  # sums over the held nodes: the order of summation


@pytest.mark.slow
@pytest.mark.parametrize("n", [2, 4])
def test_wide_stencil_split_along_x_is_bit_identical(full_result, n):
    """m = 5 (34 half offsets: the step on stacks, the energies on rows): its halo of 2 p
    exchanged too."""
    r = full_result[f"wide {n}"]
    assert r["offsets"] == 34 and r["broken"] > 100 and all(r["same"].values()), r


@pytest.mark.slow
@pytest.mark.parametrize(
    "path, n", [("rows", 2), ("rows", 4), ("stacks", 2), ("stacks", 4), ("rows ab", 2)]
)
def test_3d_block_split_along_x_is_bit_identical(full_result, path, n):
    """A fracturing 3D block (24 x 20 x 4 or 12 nodes, m = 3): slabs of 12 and 6
    x-layers. The thin block's step runs on rows, the thick one's on stacks of offsets.
    At m = 5 (24 x 20 x 8 nodes) the rows are keyed by (a, b), their windows dynamic
    along the split axis; slabs of 12 layers (a slab sends 2p = 10)."""
    r = full_result[f"block {path} {n}"]
    assert r["broken"] > 100 and all(r["same"].values()), r


@pytest.mark.slow  # verification tier
def test_a_grid_that_does_not_split_evenly_is_refused(full_result):
    assert "do not split into 3 equal slabs" in full_result["split 3"]


@pytest.mark.slow  # verification tier
@pytest.mark.parametrize("n", [2, 4])
def test_sweep_members_split_over_devices(full_result, n):
    r = full_result[f"sweep {n}"]
    assert r["u"] and r["status"] == ["completed"] * 3
    assert r["energy"] < 1e-5
    # Batches are a multiple of the device count (a short batch is padded).
    assert all((stop - start) <= (4 if n == 4 else 2) for start, stop in r["batches"])


def test_command_line_run_on_two_devices(tmp_path):
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2")
    out = subprocess.run(
        [sys.executable, "-m", "pdfrac_jax", "run", "small", "-o", "r.h5", "-q", "--devices", "2"],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr
    one = subprocess.run(
        [sys.executable, "-m", "pdfrac_jax", "run", "small", "-o", "r1.h5", "-q"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert one.returncode == 0, one.stderr
    import h5py
    import numpy as np

    with h5py.File(tmp_path / "r.h5") as a, h5py.File(tmp_path / "r1.h5") as b:
        assert np.array_equal(a["fields/u/values"][:], b["fields/u/values"][:])
    bad = subprocess.run(
        [sys.executable, "-m", "pdfrac_jax", "run", "small", "-o", "r2.h5", "--devices", "8"],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        cwd=tmp_path,
    )
    assert bad.returncode == 2 and "--xla_force_host_platform_device_count=8" in bad.stderr
