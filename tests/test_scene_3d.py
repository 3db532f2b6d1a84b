"""3D scenes: shapes, flat pre-cracks (the bonds they cut, counted independently), the
built-in 3D scene, `pdfrac info`, and the 3D run file with its XDMF sidecar."""

import subprocess
import sys
import xml.etree.ElementTree as ET

import h5py
import jax.numpy as jnp
import numpy as np
import pytest

import pdfrac_jax as pf

H = 1e-3


def _block(cracks=(), m=3.0, size=(0.02, 0.016, 0.012)):
    body = pf.Rectangle((0, 0, 0), size)
    return pf.build_lattice(body, H, m * H, cracks, dtype=jnp.float64)


def _cut(lat):
    return np.asarray(lat.bonds_in_body()) & ~np.asarray(lat.intact0)


def test_cylinder_sphere_and_box_shapes():
    cyl = pf.Cylinder((0.0, 0.0, 0.0), (0.0, 0.0, 2.0), 1.0, 4.0)  # axis length ignored
    pts = np.array([[0.9, 0, 1.9], [0.9, 0, 2.1], [0.72, 0.72, 0], [0.7, 0.7, 0]])
    assert list(cyl.contains(pts)) == [True, False, False, True]
    tilted = pf.Cylinder((1.0, 2.0, 3.0), (1.0, 1.0, 0.0), 0.5, 2.0)
    lo, hi = tilted.bounds()
    # The bounding box holds every point of the cylinder, and touches it.
    rng = np.random.default_rng(0)
    cloud = rng.uniform(lo - 0.5, hi + 0.5, (200_000, 3))
    inside = cloud[tilted.contains(cloud)]
    assert np.all(inside >= lo - 1e-12) and np.all(inside <= hi + 1e-12)
    np.testing.assert_allclose(inside.min(axis=0), lo, atol=0.03)
    np.testing.assert_allclose(inside.max(axis=0), hi, atol=0.03)
    # Volume by Monte Carlo against pi r^2 l.
    volume = np.prod(hi - lo + 1.0) * len(inside) / len(cloud)
    assert volume == pytest.approx(np.pi * 0.25 * 2.0, rel=0.02)
    with pytest.raises(pf.SceneError, match="dimensions"):
        pf.ShapeUnion(pf.Circle((0, 0), 1.0), pf.Circle((0, 0, 0), 1.0))


def test_a_through_crack_cuts_each_layer_as_the_2d_segment_cuts_the_plate():
    """The planar code (PolygonCrack) against the 2D segment code on every z-layer."""
    size = (0.02, 0.016, 0.012)
    crack3 = pf.PolygonCrack.rectangle((0.0, 0.0085, 0.0), (0.0093, 0.0085, 0.012))
    lat3 = _block((crack3,), size=size)
    crack2 = pf.Segment((0.0, 0.0085), (0.0093, 0.0085))
    lat2 = pf.build_lattice(pf.Rectangle((0, 0), size[:2]), H, 3 * H, (crack2,))
    cut3, cut2 = _cut(lat3), _cut(lat2)
    assert cut2.sum() > 0
    for k2, o in enumerate(lat2.offsets):
        k3 = lat3.offsets.index((*o, 0))
        for z in range(lat3.shape[2]):
            np.testing.assert_array_equal(cut3[k3, :, :, z], cut2[k2])


def test_a_penny_crack_cuts_its_area_times_the_crossing_density():
    """Offset o crosses a plane of unit normal n in |o . n| / h^2 bonds per unit area, so
    a disc of radius R cuts about pi R^2 / h^2 sum |o . n| bonds (its rim adds O(R / h));
    tilting the disc keeps the count close; the disc with the normal reversed is the same."""
    R = 0.005
    rows = {}
    for name, normal in (("y", (0, 1, 0)), ("tilted", (0.3, 1.0, 0.2)), ("-y", (0, -1, 0))):
        disc = pf.DiscCrack((0.01, 0.00805, 0.006), normal, R)
        rows[name] = _cut(_block((disc,)))
    lat = _block()
    for name, normal in (("y", (0, 1, 0)), ("tilted", (0.3, 1.0, 0.2))):
        n = np.asarray(normal) / np.linalg.norm(normal)
        expected = np.pi * R**2 / H**2 * np.abs(np.asarray(lat.offsets) @ n).sum()
        assert rows[name].sum() == pytest.approx(expected, rel=0.05)
    np.testing.assert_array_equal(rows["y"], rows["-y"])


def test_polygons_rectangles_and_their_halves_cut_the_same_bonds():
    lo, hi = (0.004, 0.0, 0.003), (0.015, 0.0105, 0.003)  # a flat rectangle at z = 3 mm
    rect = _cut(_block((pf.PolygonCrack.rectangle(lo, hi),)))
    corners = [(0.004, 0.0, 0.003), (0.015, 0.0, 0.003), (0.015, 0.0105, 0.003),
               (0.004, 0.0105, 0.003)]  # fmt: skip
    square = _cut(_block((pf.PolygonCrack(corners),)))
    backwards = _cut(_block((pf.PolygonCrack(corners[::-1]),)))
    # Two triangles sharing the diagonal: the union of their cuts is the rectangle's.
    halves = _cut(
        _block(
            (
                pf.PolygonCrack([corners[0], corners[1], corners[2]]),
                pf.PolygonCrack([corners[0], corners[2], corners[3]]),
            )
        )
    )
    assert rect.sum() > 0
    for other in (square, backwards, halves):
        np.testing.assert_array_equal(other, rect)
    # A tilted square (45 degrees about x) cuts about its area's share.
    c = np.sqrt(0.5)
    # Its plane z - y = 0.3 h passes through no node (a node on a crack cuts all its bonds).
    tilted = [(0.004, 0.0037, 0.004), (0.014, 0.0037, 0.004), (0.014, 0.0037 + 0.008 * c,
              0.004 + 0.008 * c), (0.004, 0.0037 + 0.008 * c, 0.004 + 0.008 * c)]  # fmt: skip
    n = np.array([0.0, -c, c])
    expected = 0.010 * 0.008 / H**2 * np.abs(np.asarray(_block().offsets) @ n).sum()
    assert _cut(_block((pf.PolygonCrack(tilted),))).sum() == pytest.approx(expected, rel=0.08)


def _scene_3d(**changes):
    d = pf.load_scene("notched_block").to_dict()
    d["grid"]["horizon"] = 2 * d["grid"]["spacing"]  # m = 2: the unrolled step, quick to compile
    d["body"]["upper"] = [0.04, 0.02, 0.01]
    d["precrack"] = [{"lower": [0.0, 0.01, 0.0], "upper": [0.01, 0.01, 0.01]}]
    d["load"] = [
        {
            "region": {"shape": "box", "lower": [0.0, 0.016, 0.0], "upper": [0.04, 0.02, 0.01]},
            "force": [0.0, 0.8e9, 0.0],
            "time_function": "ramp",
            "duration": 10e-6,
        }
    ]
    d["time"] = {"end": 10e-6}
    d["output"] = {"every": 5e-6, "fields": ["u", "damage", "W"]}
    d.update(changes)
    return pf.Scene.from_dict(d)


def test_a_3d_scene_round_trips_and_holds_every_condition():
    scene = _scene_3d(
        motion=[
            {
                "region": {"shape": "box", "lower": [0, 0, 0], "upper": [0.04, 0.002, 0.01]},
                "kind": "velocity",
                "components": ["x", "y", "z"],
                "value": [0.0, 0.0, 0.0],
                "name": "floor",
            }
        ],
        traction=[
            {
                "region": {"shape": "box", "lower": [0.038, 0, 0], "upper": [0.04, 0.02, 0.01]},
                "normal": "+x",
                "traction": [2e6, 0.0, 0.0],
            }
        ],
        no_fail=[{"region": {"shape": "box", "lower": [0, 0, 0], "upper": [0.04, 0.004, 0.01]}}],
        contact={},
        impactor=[
            {"center": [0.02, 0.01, 0.016], "radius": 0.004, "velocity": [0, 0, -5.0], "mass": 0.05}
        ],  # fmt: skip
    )
    again = pf.Scene.from_toml(scene.to_toml())
    assert again == scene
    body = scene.body.build()
    assert body.dimension == 3
    setup = scene.build()
    sim = setup.simulation
    assert sim.lattice.dim == 3 and sim.lattice.shape == (20, 10, 5)
    assert len(sim.motions) == 1 and sim.no_fail is not None and len(sim.impactors) == 1
    sol = pf.solve(setup)
    assert set(sol.reactions) == {"floor", "impactor0"}
    assert sol.reactions["floor"]["force"].shape[-1] == 3
    assert np.all(np.isfinite(np.asarray(sol.fields["u"])))


def test_3d_run_file_layout_units_and_xdmf(tmp_path):
    setup = _scene_3d().build()
    out = tmp_path / "block.h5"
    pf.solve(setup, output=str(out))
    sol = pf.solve(setup)  # the same run in memory (a run with a file keeps no fields)
    run = pf.read_run(str(out))
    assert run.z is not None and run.z.shape == (5,)
    for name in ("u", "damage", "W"):
        np.testing.assert_array_equal(run.fields[name], np.asarray(sol.fields[name]))
    with h5py.File(out) as f:
        assert f["fields/u/values"].shape == (3, 5, 10, 20, 3)  # [frame, z, y, x, component]
        assert f["grid/material"].shape == (5, 10, 20)
        assert f["energies/elastic"].attrs["units"] == "J"
        assert f.attrs["units"] == "SI (m, s, kg)"
        u = f["fields/u/values"][2]
    # The file's [z, y, x, c] is the solver's [c, x, y, z] transposed.
    np.testing.assert_array_equal(u, np.asarray(sol.fields["u"][2]).transpose(3, 2, 1, 0))
    root = ET.parse(tmp_path / "block.xdmf").getroot()
    grids = root.findall(".//Grid[@GridType='Uniform']")
    assert len(grids) == 3
    topology = grids[0].find("Topology")
    assert (
        topology.get("TopologyType") == "3DCoRectMesh" and topology.get("Dimensions") == "5 10 20"
    )
    origin, steps = (item.text.split() for item in grids[0].find("Geometry"))
    np.testing.assert_allclose([float(x) for x in origin], [0.001] * 3, rtol=1e-6)
    np.testing.assert_allclose([float(x) for x in steps], [0.002] * 3, rtol=1e-6)
    dims = {a.get("Name"): a.find("DataItem").get("Dimensions") for a in grids[0].iter("Attribute")}
    assert dims["u"] == "5 10 20 3" and dims["damage"] == "5 10 20"


@pytest.mark.slow  # verification tier (20 s of the default run)
def test_pdfrac_scene_and_info_show_the_builtin_3d_scene():
    listing = subprocess.run(
        [sys.executable, "-m", "pdfrac_jax", "scene"], capture_output=True, text=True, check=True
    ).stdout
    assert "notched_block" in listing and "(3D)" in listing
    info = subprocess.run(
        [sys.executable, "-m", "pdfrac_jax", "info", "notched_block", "--no-timing"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "100 x 50 x 10 (m = eps/h = 3, 46 half offsets)" in info
    assert "material nodes:   50000" in info


def test_a_3d_grid_that_does_not_fit_is_refused_before_allocating():
    d = pf.load_scene("notched_block").to_dict()
    d["grid"] = {"spacing": 2e-5, "horizon": 6e-5}  # 1e4 x 5e3 x 1e3 nodes
    with pytest.raises(pf.SceneError, match=r"needs about .* GiB .* more than"):
        pf.Scene.from_dict(d).build()
