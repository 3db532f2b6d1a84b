"""The seed's branching glass plate as a thin 3D slab: when and where its crack branches,
beside the 2D plate on the same grid.

    python examples/glass_slab.py [--spacing 4e-3] [--layers 4] [--end 900e-6] [--out DIR]

The plate of `paper_branching` (0.96 x 0.48 m, a notch to 0.24 m, 0.3e9 N/m^3 on the top
and bottom strips) becomes a slab `--layers` nodes thick; the notch is a rectangle
through the thickness, the load strips boxes through it. The 2D plate is calibrated by
the 2D closed forms (nu = 1/3, plane stress), the slab by the 3D ones (nu = 1/4), both
from E = 72 GPa and Gc = 135 J/m^2; the time step is each lattice's 0.9 x its limit.
Branching: the first frame from which the 2D plate's trace has two tips that persist
(`analysis.crack_history`), in the slab the first frame from which half its layers have
(`analysis.crack_history_3d`); the branch point is the mid-layer's.
"""

import argparse
import os

import numpy as np

import pdfrac_jax as pf
from pdfrac_jax.analysis import crack_history, crack_history_3d


def plate_scenes(spacing: float, layers: int, end: float) -> tuple[pf.Scene, pf.Scene]:
    base = pf.load_scene("paper_branching").to_dict()
    base["grid"] = {"spacing": spacing, "horizon": 3 * spacing}
    base["time"] = {"end": end}
    base["output"] = {"every": 10e-6, "fields": ["damage"]}
    plate = dict(base, title=f"seed's plate, 2D, h = {spacing * 1e3:g} mm")
    thickness = layers * spacing
    slab = dict(base, title=f"seed's plate as a slab {thickness * 1e3:g} mm thick (3D)")
    slab["body"] = {"shape": "box", "lower": [0.0, 0.0, 0.0], "upper": [0.96, 0.48, thickness]}
    slab["material"] = {k: v for k, v in base["material"].items() if k != "poisson_ratio"}
    slab["precrack"] = [{"lower": [0.0, 0.24, 0.0], "upper": [0.24, 0.24, thickness]}]
    slab["load"] = []
    for load in base["load"]:
        region = load["region"]
        slab["load"].append(
            dict(
                load,
                force=[*load["force"], 0.0],
                region={
                    "shape": "box",
                    "lower": [*region["lower"], 0.0],
                    "upper": [*region["upper"], thickness],
                },
            )
        )
    return pf.Scene.from_dict(plate), pf.Scene.from_dict(slab)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--spacing", type=float, default=4e-3, help="grid spacing h (m)")
    parser.add_argument("--layers", type=int, default=4, help="nodes across the thickness")
    parser.add_argument("--end", type=float, default=900e-6, help="simulated time (s)")
    parser.add_argument("--out", default=None, help="folder for the two run files")
    args = parser.parse_args(argv)
    plate, slab = plate_scenes(args.spacing, args.layers, args.end)
    rows = {}
    for name, scene in (("plate", plate), ("slab", slab)):
        setup = scene.build()
        output = None
        if args.out:
            os.makedirs(args.out, exist_ok=True)
            output = os.path.join(args.out, f"glass_{name}.h5")
        sol = pf.solve(setup, output=output, overwrite=True, keep_frames=True)
        lattice = setup.simulation.lattice
        coordinates = lattice.coordinates()
        damage, times = np.asarray(sol.fields["damage"]), np.asarray(sol.times)
        if lattice.dim == 2:
            hist = crack_history(damage, times, *coordinates, start_x=0.24)
            when, where = hist.branching_time, hist.branching_point
        else:
            hist = crack_history_3d(damage, times, coordinates, start_x=0.24)
            mid = hist.sections[len(hist.layers) // 2]
            when, where = hist.branching_time, mid.branching_point
        rows[name] = (when, where)
        print(
            f"{scene.title}: {lattice.shape} nodes, {setup.n_steps} steps of {setup.dt:.3g} s, "
            f"wall {sol.wall_time:.1f} s"
        )
        if when is None:
            print("  branching: none")
        else:
            point = "" if where is None else f" at ({where[0]:.3f}, {where[1]:.3f}) m"
            print(f"  branching: {when * 1e6:.0f} us{point}")
    (t2, _), (t3, _) = rows["plate"], rows["slab"]
    if t2 is not None and t3 is not None:
        print(f"slab against plate: branching {1e6 * (t3 - t2):+.0f} us")


if __name__ == "__main__":
    main()
