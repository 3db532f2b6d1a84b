"""The body force at which the seed's pre-notched plate starts to branch, found by sweeps.

The paper's plate (h = 2 mm, eps = 3h, dt = 5e-7 s, 900 us) runs a straight crack at
b = 0.2e9 N/m^3 and a branching one at 0.3e9. A first sweep spans 0.2e9..0.3e9; each
further sweep refines between the largest force that did not branch and the smallest
that did. All members of a sweep run in one vmapped batch (one compile); the crack
read-outs come from the sweep's summary (branching = two tips persisting over two
damage frames, 5 us apart).

    python examples/branching_threshold.py [--members 6] [--rounds 2] [--out DIR]

Writes DIR/branching_threshold_round<k>.h5 (+ .csv), DIR/branching_threshold.png and
DIR/branching_threshold.txt (the table of every member).
"""

import argparse
import os
import time

import numpy as np

import pdfrac_jax as pf


def plate(end: float) -> pf.Scene:
    """The paper's plate, saving only what the read-outs need: damage every 5 us."""
    data = pf.load_scene("paper_branching").to_dict()
    data["time"] = {**data["time"], "end": end}
    data["output"] = {"every": 5e-6, "fields": ["damage"]}
    return pf.Scene.from_dict(data)


def sweep_forces(scene, forces, path):
    vary = {"load.0.force.1": list(forces), "load.1.force.1": [-f for f in forces]}
    sweep = pf.Sweep.from_scene(scene, vary, zipped=True)
    t0 = time.perf_counter()
    sol = pf.solve_sweep(sweep, output=path, overwrite=True, progress=True)
    return sol, time.perf_counter() - t0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--low", type=float, default=0.2e9, help="N/m^3")
    parser.add_argument("--high", type=float, default=0.3e9, help="N/m^3")
    parser.add_argument("--members", type=int, default=6, help="members per sweep")
    parser.add_argument("--rounds", type=int, default=2, help="sweeps (1 + refinements)")
    parser.add_argument("--end", type=float, default=900e-6, help="simulated time (s)")
    parser.add_argument("--out", default="branching_threshold", help="output folder")
    args = parser.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    scene = plate(args.end)

    rows = []  # (force, branching time or nan, branching x, y, length, mean speed, round)
    low, high = args.low, args.high
    forces = np.linspace(low, high, args.members)
    for k in range(args.rounds):
        path = os.path.join(args.out, f"branching_threshold_round{k}.h5")
        sol, wall = sweep_forces(scene, forces, path)
        s = sol.summary
        for i, f in enumerate(forces):
            rows.append(
                (
                    f,
                    s["branching_time"][i],
                    s["branching_x"][i],
                    s["branching_y"][i],
                    s["crack_length"][i],
                    s["mean_tip_speed"][i],
                    k,
                    sol.status[i],
                )
            )
        print(
            f"round {k}: {len(forces)} members in {wall:.1f} s "
            f"({sol.member_ms_per_step:.2f} ms per member-step)"
        )
        done = sorted(rows, key=lambda r: r[0])
        straight = [r[0] for r in done if not np.isfinite(r[1])]
        branched = [r[0] for r in done if np.isfinite(r[1])]
        if not straight or not branched:
            print("no change of behaviour in the range; nothing to refine")
            break
        low = (
            max(f for f in straight if f < min(branched))
            if any(f < min(branched) for f in straight)
            else low
        )
        high = min(branched)
        forces = np.linspace(low, high, args.members + 2)[1:-1]  # inside the bracket
    rows.sort(key=lambda r: r[0])
    lines = [
        f"{'b (N/m^3)':>12} {'branching t (us)':>17} {'at x, y (m)':>16} {'crack (m)':>10} "
        f"{'speed (m/s)':>12} round  status"
    ]
    for f, t, x, y, length, speed, k, status in rows:
        when = f"{t * 1e6:17.1f}" if np.isfinite(t) else f"{'none':>17}"
        where = f"{x:7.3f}, {y:6.3f}" if np.isfinite(x) else f"{'':>15}"
        lines.append(f"{f:12.4g} {when} {where:>16} {length:10.3f} {speed:12.0f} {k:5d}  {status}")
    straight = [r for r in rows if not np.isfinite(r[1])]
    branched = [r for r in rows if np.isfinite(r[1])]
    if straight and branched:
        first = branched[0]
        lines.append(
            f"first branching at b = {first[0]:.4g} N/m^3 ({first[1] * 1e6:.0f} us, at x = "
            f"{first[2]:.3f} m); largest straight below it: b = "
            f"{max((r[0] for r in straight if r[0] < first[0]), default=float('nan')):.4g}"
        )
        above = [r[0] for r in straight if r[0] > first[0]]
        if above:  # not monotone: the last straight member bounds where branching is certain
            steady = min(r[0] for r in branched if r[0] > max(above))
            lines.append(
                f"not monotone: straight again at b = {', '.join(f'{f:.4g}' for f in above)}; "
                f"every member from b = {steady:.4g} N/m^3 on branches"
            )
    text = "\n".join(lines)
    print(text)
    with open(os.path.join(args.out, "branching_threshold.txt"), "w") as fh:
        fh.write(text + "\n")
    _figure(rows, os.path.join(args.out, "branching_threshold.png"))
    return rows


def _figure(rows, path):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no figure (pip install matplotlib)")
        return
    f = np.asarray([r[0] for r in rows]) / 1e9
    t = np.asarray([r[1] for r in rows]) * 1e6
    length = np.asarray([r[4] for r in rows])
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.4))
    ok = np.isfinite(t)
    a.plot(f[ok], t[ok], "o-", label="branching time")
    a.plot(
        f[~ok],
        np.full((~ok).sum(), np.nan if ok.all() else 900.0),
        "x",
        color="gray",
        label="no branching by 900 us",
    )
    a.set_xlabel("body force b (1e9 N/m$^3$)")
    a.set_ylabel("branching time (us)")
    a.legend(fontsize=8)
    b.plot(f, length, "o-")
    b.set_xlabel("body force b (1e9 N/m$^3$)")
    b.set_ylabel("grown crack length at the end (m)")
    fig.suptitle("Seed section 9 plate: where branching begins (sweeps)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"figure: {path}")


if __name__ == "__main__":
    main()
