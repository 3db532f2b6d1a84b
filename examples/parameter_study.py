"""A parameter study: how far the small scene's crack grows as the break ratio k
(bonds break at r > k r_c) goes from 2 to 4, each member a modified copy of one scene.

    python examples/parameter_study.py [--ratios 2,2.5,3,3.5,4] [--end 100e-6]
"""

import argparse
import time

import numpy as np

import pdfrac_jax as pf


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--ratios", default="2,2.5,3,3.5,4")
    parser.add_argument("--end", type=float, default=100e-6, help="simulated time (s)")
    args = parser.parse_args(argv)

    base = pf.load_scene("small").to_dict()
    print(f"{'k':>5} {'crack (m)':>10} {'D (J/m)':>10} {'failure (J/m)':>14} {'wall s':>7}")
    rows = []
    for ratio in (float(r) for r in args.ratios.split(",")):
        data = {**base, "model": {**base.get("model", {}), "break_ratio": ratio}}
        data["time"] = {**base["time"], "end": args.end}
        data["output"] = {"every": 10e-6, "fields": ["damage"]}
        setup = pf.Scene.from_dict(data).build()
        t0 = time.perf_counter()
        sol = pf.solve(setup)
        x, y = setup.simulation.lattice.coordinates()
        hist = pf.analysis.crack_history(
            sol.fields["damage"], sol.field_times["damage"], x, y, start_x=0.05
        )
        e = sol.energies
        rows.append((ratio, hist.length[-1], e["damage"][-1], e["failure"][-1]))
        print(
            f"{ratio:5.2f} {hist.length[-1]:10.4f} {e['damage'][-1]:10.4g} "
            f"{e['failure'][-1]:14.4g} {time.perf_counter() - t0:7.2f}"
        )
    return np.asarray(rows)


if __name__ == "__main__":
    main()
