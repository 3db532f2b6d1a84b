"""The seed's two plates with the lattice calibration of calibration/glass_fit.toml.

    pdfrac calibrate calibration/glass.toml      # writes calibration/glass_fit.toml
    python examples/paper_calibrated.py

Merges the fitted [model] into the built-in paper scenes, runs them (damage every 5 us)
and prints the crack outcome next to the closed-form calibration's.
"""

import pathlib
import time
import tomllib

import pdfrac_jax as pf

ROOT = pathlib.Path(__file__).resolve().parents[1]


def outcome(scene: pf.Scene) -> dict:
    data = scene.to_dict()
    data["output"] = {"every": 5e-6, "fields": ["damage"]}
    scene = pf.Scene.from_dict(data)
    t0 = time.perf_counter()
    sol = pf.run_scene(scene)
    wall = time.perf_counter() - t0
    sim = scene.build().simulation
    x, y = sim.lattice.coordinates()
    h = pf.analysis.crack_history(
        sol.fields["damage"], sol.field_times["damage"], x, y, start_x=0.24
    )
    grown = h.times[[len(t) > 0 for t in h.tips]]
    e = sol.energies
    return dict(
        wall=wall,
        first_tip=float(grown[0]) if len(grown) else None,
        branching=h.branching_time,
        branch_point=h.branching_point,
        final_tips=[tuple(round(float(c), 3) for c in t) for t in h.tips[-1]],
        residual=float(max(abs(e["residual"])) / e["external_work"][-1]),
    )


def main():
    fit = tomllib.loads((ROOT / "calibration" / "glass_fit.toml").read_text())
    for name in ("paper_straight", "paper_branching"):
        base = pf.load_scene(name)
        data = base.to_dict()
        data["model"] = fit["model"]
        calibrated = pf.Scene.from_dict(data)
        for label, scene in (("closed form", base), ("lattice fit", calibrated)):
            r = outcome(scene)
            tip = f"{r['first_tip'] * 1e6:.0f} us" if r["first_tip"] else "none"
            br = (
                f"{r['branching'] * 1e6:.0f} us at {tuple(round(c, 3) for c in r['branch_point'])}"
                if r["branching"]
                else "none"
            )
            print(
                f"{name:16s} {label:12s}: first tip {tip}, branching {br}, tips at 900 us "
                f"{r['final_tips']}, residual {r['residual']:.1e}, {r['wall']:.0f} s"
            )


if __name__ == "__main__":
    main()
