"""A custom scene built in Python: a glass plate with a hole and a slanted notch, pulled
apart by body forces on its top and bottom strips; the crack read-outs at the end.

    python examples/custom_scene.py [--out plate_with_hole.h5] [--end 60e-6]
"""

import argparse

import numpy as np

import pdfrac_jax as pf
from pdfrac_jax import scene as sc


def plate_with_hole(end: float) -> pf.Scene:
    h = 2e-3
    width, height = 0.16, 0.08
    strip = 3 * h  # the loads act on eps-strips, as in the seed's plates
    return pf.Scene(
        title="glass plate with a hole and a slanted notch",
        grid=sc.GridSpec(spacing=h, horizon=3 * h),
        body=sc.BodySpec(
            shape="rectangle",
            lower=(0.0, 0.0),
            upper=(width, height),
            subtract=(sc.ShapeSpec(shape="circle", center=(0.11, 0.04), radius=0.012),),
        ),
        material=sc.MaterialSpec(youngs_modulus=72e9, fracture_energy=135.0, density=2440.0),
        precrack=(sc.PrecrackSpec(start=(0.0, 0.035), end=(0.04, 0.045)),),
        load=tuple(
            sc.LoadSpec(
                region=sc.ShapeSpec(shape="rectangle", lower=(0.0, y0), upper=(width, y0 + strip)),
                force=(0.0, sign * 0.8e9),
                time_function="ramp",
                duration=10e-6,
            )
            for y0, sign in ((height - strip, 1.0), (0.0, -1.0))
        ),
        time=sc.TimeSpec(end=end),
        output=sc.OutputSpec(every=5e-6, fields=("u", "damage")),
    )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default=None, help="HDF5 run file (default: keep in memory)")
    parser.add_argument("--end", type=float, default=60e-6, help="simulated time (s)")
    args = parser.parse_args(argv)

    scene = plate_with_hole(args.end)
    setup = scene.build()
    print(
        f"{scene.title}: {setup.simulation.lattice.shape} nodes, {setup.n_steps} steps of "
        f"{setup.dt:.3g} s ({setup.dt / setup.dt_limit:.0%} of the stability limit)"
    )
    sol = pf.solve(setup, output=args.out, keep_frames=True)
    x, y = setup.simulation.lattice.coordinates()
    hist = pf.analysis.crack_history(
        sol.fields["damage"], sol.field_times["damage"], x, y, start_x=0.04
    )
    e = sol.energies
    print(
        f"final: K = {e['kinetic'][-1]:.4g} J/m, E = {e['elastic'][-1]:.4g} J/m, "
        f"D = {e['damage'][-1]:.4g} J/m, W_ext = {e['external_work'][-1]:.4g} J/m"
    )
    print(f"energy residual / external work: {abs(e['residual'][-1]) / e['external_work'][-1]:.2e}")
    print(
        f"crack grown: {hist.length[-1]:.4f} m; broken-bond share of nodes > 0.3: "
        f"{np.mean(sol.fields['damage'][-1] > 0.3):.3%}"
    )
    return sol


if __name__ == "__main__":
    main()
