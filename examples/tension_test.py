"""A displacement-controlled tension test: a glass bar held at its left grip and pulled
slowly at its right grip; Young's modulus from the reaction force over the gauge strain,
against the lattice's own modulus, and the first wave's transit in the force record.

    python examples/tension_test.py [--out DIR] [--rows 100] [--spacing 1e-3]

The bar is 3 x its width long. Both grips hold u_x only (a band of one horizon each; u_y
is free, so the bar contracts laterally: uniaxial stress, plane stress); the right
grip's velocity ramps up over `--ramp` and then stays constant. Strain: the difference
of the mean u_x on two gauge lines at 1/3 and 2/3 of the length over their distance;
stress: the right grip's reaction over the width. The modulus is the least-squares
slope of stress against strain over the last half of the record (the record's waves
average out). Near the free edges a peridynamic bar is softer (bonds missing within a
horizon of the surface): about 0.5 horizon of the width is lost, 0.5% at 100 rows.
"""

import argparse
import os

import jax
import numpy as np

import pdfrac_jax as pf
from pdfrac_jax import scene as sc
from pdfrac_jax.calibrate import effective_properties


def tension_scene(rows: int, spacing: float, speed: float, ramp: float, end: float) -> pf.Scene:
    h = spacing
    width = rows * h
    length = 3 * width
    grip = 3 * h
    band = dict(shape="rectangle")
    return pf.Scene(
        title=f"tension test: glass bar {length * 1e3:.0f} x {width * 1e3:.0f} mm",
        precision="float64",
        grid=sc.GridSpec(spacing=h, horizon=3 * h),
        body=sc.BodySpec(shape="rectangle", lower=(0.0, 0.0), upper=(length, width)),
        material=sc.MaterialSpec(youngs_modulus=72e9, fracture_energy=135.0, density=2440.0),
        model=sc.ModelSpec(degradation="elastic"),
        motion=(
            sc.MotionSpec(
                name="fixed",
                region=sc.ShapeSpec(**band, lower=(0.0, 0.0), upper=(grip, width)),
                kind="displacement",
                components=("x",),
                value=(0.0,),
            ),
            sc.MotionSpec(
                name="pulled",
                region=sc.ShapeSpec(**band, lower=(length - grip, 0.0), upper=(length, width)),
                kind="velocity",
                components=("x",),
                value=(speed,),
                time_function="ramp",
                duration=ramp,
            ),
        ),
        time=sc.TimeSpec(end=end),
        output=sc.OutputSpec(every=end / 200, fields=("u",)),
    )


def measure(setup, sol) -> dict:
    """Modulus from the reaction and the gauge strain; the first arrival at the fixed grip."""
    sim = setup.simulation
    x, _ = sim.lattice.coordinates()
    length = x[-1] + 0.5 * float(sim.lattice.spacing)
    width = sim.lattice.shape[1] * float(sim.lattice.spacing)
    gauges = [int(np.argmin(np.abs(x - f * length))) for f in (1 / 3, 2 / 3)]
    ux = sol.fields["u"][:, 0]
    strain = (ux[:, gauges[1]].mean(axis=1) - ux[:, gauges[0]].mean(axis=1)) / (
        x[gauges[1]] - x[gauges[0]]
    )
    reactions = {k: v["force"] for k, v in sol.reactions.items()}
    stress = reactions["pulled"][:, 0] / width
    late = slice(len(strain) // 2, None)
    modulus = float(np.dot(stress[late], strain[late]) / np.dot(strain[late], strain[late]))
    props = effective_properties(sim.model, float(sim.lattice.spacing), float(sim.lattice.horizon))
    # The square lattice is not quite isotropic (C_1111 / (lambda + 2 mu) = 1.043 at m = 3):
    # a bar along x under uniaxial stress has E_x = C_1111 - C_1122^2 / C_2222.
    C = np.asarray(props["tensor"])
    lattice_E = float(C[0, 0, 0, 0] - C[0, 0, 1, 1] ** 2 / C[1, 1, 1, 1])
    fixed = np.abs(reactions["fixed"][:, 0])
    pulled = np.abs(reactions["pulled"][:, 0])
    # The first arrival: the fixed grip's force passes 5% of the pulled grip's at that time
    # (both ramp up from zero); the plane-stress P wave crosses between the grips' inner edges.
    arrival = sol.times[np.argmax(fixed > 0.05 * np.maximum(pulled, 1e-30))]
    grip = 3 * float(sim.lattice.spacing)
    c_p = float(props["p_wave_speed"])
    e = sol.energies
    scale = e["kinetic"] + e["elastic"] + np.abs(e["external_work"])
    return dict(
        modulus=modulus,
        lattice_modulus=lattice_E,
        isotropic_modulus=float(props["youngs_modulus"]),
        error=modulus / lattice_E - 1,
        strain=strain,
        stress=stress,
        reactions=reactions,
        arrival=float(arrival),
        transit=(length - 2 * grip) / c_p,
        c_p=c_p,
        residual=float(np.max(np.abs(e["residual"][20:]) / np.maximum(scale[20:], 1e-300))),
        width=width,
        length=length,
    )


def plot(result, times, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for name, style in (("pulled", "-"), ("fixed", "--")):
        a1.plot(times * 1e6, result["reactions"][name][:, 0] * 1e-3, style, label=f"{name} grip")
    a1.axvline(result["transit"] * 1e6, color="gray", lw=0.8, ls=":")
    a1.text(
        result["transit"] * 1e6,
        a1.get_ylim()[1] * 0.9,
        f"  grip-to-grip P-wave transit {result['transit'] * 1e6:.0f} us",
        fontsize=8,
    )
    a1.set(xlabel="t (us)", ylabel="reaction force x (kN per m of thickness)")
    a1.set_title("reaction forces", fontsize=10)
    a1.legend(fontsize=8)
    a2.plot(result["strain"] * 1e6, result["stress"] * 1e-6, ".", ms=3, label="run")
    s = np.linspace(0, result["strain"].max(), 2)
    a2.plot(s * 1e6, result["lattice_modulus"] * s * 1e-6, "k-", lw=0.8, label="lattice E_x")
    a2.set(xlabel="gauge strain (1e-6)", ylabel="stress = force / width (MPa)")
    a2.set_title(
        f"E measured {result['modulus'] / 1e9:.2f} GPa, lattice "
        f"{result['lattice_modulus'] / 1e9:.2f} GPa ({100 * result['error']:+.2f}%)",
        fontsize=10,
    )
    a2.legend(fontsize=8)
    for a in (a1, a2):
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rows", type=int, default=100, help="nodes across the width")
    parser.add_argument("--spacing", type=float, default=1e-3, help="grid spacing h (m)")
    parser.add_argument("--speed", type=float, default=0.02, help="grip speed (m/s)")
    parser.add_argument("--transits", type=float, default=12.0, help="run length (P transits)")
    parser.add_argument("--out", default=None, help="folder for tension_test.png and the run")
    args = parser.parse_args(argv)
    jax.config.update("jax_enable_x64", True)  # the bar runs in float64

    width = args.rows * args.spacing
    transit = 3 * width / 5600.0
    # Times on a 2 us grid, so that the steps land on every save (200 frames).
    end = 400e-6 * max(1, round(args.transits * transit / 400e-6))
    ramp = 2e-6 * max(1, round(4 * transit / 2e-6))
    scene = tension_scene(args.rows, args.spacing, args.speed, ramp=ramp, end=end)
    setup = scene.build()
    output = None if args.out is None else os.path.join(args.out, "tension_test.h5")
    if args.out:
        os.makedirs(args.out, exist_ok=True)
    sol = pf.solve(setup, output=output, overwrite=True, keep_frames=True)
    result = measure(setup, sol)
    print(
        f"{scene.title}: {setup.simulation.lattice.shape} nodes, {setup.n_steps} steps, "
        f"wall {sol.wall_time:.1f} s ({sol.ms_per_step:.2f} ms/step)"
    )
    print(
        f"Young's modulus: measured {result['modulus'] / 1e9:.3f} GPa, lattice E_x "
        f"{result['lattice_modulus'] / 1e9:.3f} GPa, error {100 * result['error']:+.2f}% "
        f"(the lattice's isotropic-pair E: {result['isotropic_modulus'] / 1e9:.3f} GPa)"
    )
    print(
        f"first arrival at the fixed grip: {result['arrival'] * 1e6:.1f} us; P-wave transit "
        f"between the grips {result['transit'] * 1e6:.1f} us (c_P = {result['c_p']:.0f} m/s)"
    )
    print(f"energy residual: max {result['residual']:.2e} of K + E + |W_ext| (from step 20)")
    if args.out:
        plot(result, sol.times, os.path.join(args.out, "tension_test.png"))
        print(f"figure: {os.path.join(args.out, 'tension_test.png')}")


if __name__ == "__main__":
    main()
