"""Run the seed's two section-9 plates end to end and write their figures.

    python examples/paper_figures.py [--out out/paper]

For each of paper_straight (0.2e9 N/m^3) and paper_branching (0.3e9 N/m^3): runs the
built-in scene to OUT/<name>.h5 (u, damage, W, Z every 50 us, damage every 5 us), writes
the figures to OUT/<name>_figures/ and prints wall time, branching, tip speeds, the
W-peak distances and the Griffith ratio. Needs the `figures` extra (matplotlib).
"""

import argparse
import os
import time

import pdfrac_jax as pf
from pdfrac_jax.analysis import read_run, summary_lines, write_figures


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default="out/paper", help="output folder")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    for name in ("paper_straight", "paper_branching"):
        path = os.path.join(args.out, f"{name}.h5")
        t0 = time.perf_counter()
        sol = pf.run_scene(pf.load_scene(name), path)
        wall = time.perf_counter() - t0
        result = write_figures(path, os.path.join(args.out, f"{name}_figures"))
        e = read_run(path).energies
        residual = max(abs(e["residual"])) / e["external_work"][-1]
        print(
            f"== {name}: run {wall:.1f} s ({sol.ms_per_step:.2f} ms/step steady), "
            f"max |residual| / W_ext = {residual:.2e}"
        )
        for line in summary_lines(result):
            print("   " + line)


if __name__ == "__main__":
    main()
