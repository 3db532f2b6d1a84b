"""An impact on the seed's glass: a disc at the top edge of a glass plate starts with a
downward velocity (an initial-velocity region, `[[initial.parts]]`), strikes the plate
it belongs to and cracks it; the energy balance K + E + D = K(0) through the fracture.

    python examples/glass_impact.py [--out DIR] [--speed 30] [--spacing 1e-3] [--end 150e-6]
        [--safety 0.45]

Plate 240 x 120 mm of the seed's glass (E 72 GPa, Gc 135 J/m^2, rho 2440 kg/m^3, the
README's calibration), free edges, nothing else loading it. The part is the half disc
of radius 15 mm at the middle of the top edge, moving at (0, -speed) at t = 0; it is the
plate's own material (its bonds to the rest are intact), so it stands for an impactor
that has just struck and stuck. Without contact (a later issue) a separate impactor
would pass through the plate; this is the scene the initial-velocity region can hold.
The material law is the seed's convex-concave potential with C^- = 100 C^+ (compressive
inflection at 10 r_c): the seed's exponential profile is as soft in compression as in
tension, its compressive inflection r_c is a strain of 1e-3 on the shortest bond at
h = 1 mm (a particle speed of ~6 m/s in glass), and past it the struck material offers
no resistance: at 60 m/s the part passed through the plate with E < 0.3% of K(0).

The time step is 0.45 of the stability limit (`--safety`): a velocity that jumps at the
part's edge excites the grid-scale modes, where velocity Verlet's energy error is
largest. Measured on this plate (1 mm): at 0.9 of the limit the start alone puts 3.4%
(5 m/s, exponential, nothing breaks) to 4% (10 m/s) of K(0) into the residual, and at
30 m/s the fracture that follows raises it to 19% by 100 us; at 0.45 it stays at 0.4%.
"""

import argparse
import os

import numpy as np

import pdfrac_jax as pf
from pdfrac_jax import scene as sc

WIDTH, HEIGHT, RADIUS = 0.24, 0.12, 0.015


def impact_scene(spacing: float, speed: float, end: float, safety: float = 0.45) -> pf.Scene:
    h = spacing
    return pf.Scene(
        title=f"glass plate struck at {speed:g} m/s by a part of itself",
        grid=sc.GridSpec(spacing=h, horizon=3 * h),
        body=sc.BodySpec(shape="rectangle", lower=(0.0, 0.0), upper=(WIDTH, HEIGHT)),
        material=sc.MaterialSpec(youngs_modulus=72e9, fracture_energy=135.0, density=2440.0),
        model=sc.ModelSpec(potential="convex_concave", compression_ratio=100.0),
        initial=sc.InitialSpec(
            parts=(
                sc.PartSpec(
                    region=sc.ShapeSpec(shape="circle", center=(WIDTH / 2, HEIGHT), radius=RADIUS),
                    velocity=(0.0, -speed),
                ),
            )
        ),
        time=sc.TimeSpec(end=end, safety=safety),
        output=sc.OutputSpec(every=end / 30, fields=("damage",)),
    )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--speed", type=float, default=30.0, help="the part's speed (m/s)")
    parser.add_argument("--spacing", type=float, default=1e-3, help="grid spacing h (m)")
    parser.add_argument("--end", type=float, default=150e-6, help="simulated time (s)")
    parser.add_argument("--safety", type=float, default=0.45, help="dt / stability limit")
    parser.add_argument("--out", default=None, help="folder for the run and the figure")
    args = parser.parse_args(argv)

    scene = impact_scene(args.spacing, args.speed, args.end, args.safety)
    setup = scene.build()
    output = None
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        output = os.path.join(args.out, "glass_impact.h5")
    sol = pf.solve(setup, output=output, overwrite=True, keep_frames=True)
    e = sol.energies
    total = e["kinetic"] + e["elastic"] + e["damage"]
    k0 = float(e["kinetic"][0])
    drift = float(np.max(np.abs(total - total[0])) / k0)
    lattice = setup.simulation.lattice
    h2 = float(lattice.spacing) ** 2
    cracked = sol.fields["damage"][-1] > pf.analysis.CRACK_THRESHOLD
    print(
        f"{scene.title}: {lattice.shape} nodes, {setup.n_steps} steps of {setup.dt:.3g} s; "
        f"wall {sol.wall_time:.1f} s"
    )
    print(
        f"K(0) = {k0:.4g} J/m; at the end K {e['kinetic'][-1]:.4g}, E {e['elastic'][-1]:.4g}, "
        f"D {e['damage'][-1]:.4g} J/m (D / K(0) = {e['damage'][-1] / k0:.3f})"
    )
    print(f"energy balance: max |K + E + D - K(0)| = {drift:.2e} K(0); W_ext = 0")
    print(f"cracked area: {cracked.sum() * h2 * 1e6:.0f} mm^2 of nodes with damage > 0.3")
    if args.out:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        x, y = lattice.coordinates()
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 3.6))
        a1.imshow(
            sol.fields["damage"][-1].T,
            origin="lower",
            extent=[x[0] * 1e3, x[-1] * 1e3, y[0] * 1e3, y[-1] * 1e3],
            cmap="Greys",
            vmin=0,
            vmax=1,
        )
        a1.set(xlabel="x (mm)", ylabel="y (mm)")
        a1.set_title(f"damage at {sol.times[-1] * 1e6:.0f} us", fontsize=10)
        t_us = sol.times * 1e6
        for key, label in (("kinetic", "K"), ("elastic", "E"), ("damage", "D")):
            a2.plot(t_us, e[key] / k0, label=label)
        a2.plot(t_us, total / k0, "k--", label="K + E + D")
        a2.set(xlabel="t (us)", ylabel="energy / K(0)")
        a2.set_title(f"energy balance (max drift {drift:.1e} K(0))", fontsize=10)
        a2.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, 0.93), ncol=4)
        a2.grid(alpha=0.3)
        fig.tight_layout()
        path = os.path.join(args.out, "glass_impact.png")
        fig.savefig(path, dpi=110)
        plt.close(fig)
        print(f"figure: {path}")


if __name__ == "__main__":
    main()
