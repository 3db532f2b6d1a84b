"""`pdfrac bench --memory`: measured peak memory of runs against the estimate that
`Scene.build` checks before allocating (`pdfrac_jax.scene.estimate_size`)."""

import os
import subprocess
import sys

# (built-in scene, spacing h (m), m = eps/h, precision): 5 k to 0.94 M nodes, m = 3 to 8.
CASES = (
    ("small", 0.002, 3.0, "float32"),
    ("paper_branching", 0.002, 3.0, "float32"),
    ("paper_branching", 0.002, 3.0, "float64"),
    ("paper_branching", 0.001, 3.0, "float32"),
    ("paper_branching", 0.001, 3.0, "float64"),
    ("paper_branching", 0.0007, 3.0, "float32"),
    ("paper_branching", 0.002, 6.0, "float32"),
    ("small", 0.002, 8.0, "float32"),
)

# Run in a fresh process: the scene at that grid (dt chosen by the scene, no pre-crack
# change), 200 steps through `solve`; prints its peak RSS in bytes.
_CHILD = """
import resource, sys, jax
name, h, m, precision = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
if precision == "float64":
    jax.config.update("jax_enable_x64", True)
import pdfrac_jax as pf
data = pf.load_scene(name).to_dict()
data["grid"] = {"spacing": h, "horizon": m * h}
data["precision"] = precision
data["time"] = {k: v for k, v in data["time"].items() if k != "dt"}
setup = pf.Scene.from_dict(data).build()
pf.solve(setup, n_steps=min(setup.n_steps, 200))
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)
"""


def bench_memory(out=print) -> list[dict]:
    """Peak RSS of 200-step runs against the size estimate, one fresh process each."""
    import pdfrac_jax as pf
    from pdfrac_jax.scene import estimate_size

    rows = []
    out("peak memory of 200-step runs (fresh process each) against the estimate:")
    for name, h, m, precision in CASES:
        data = pf.load_scene(name).to_dict()
        data["grid"] = {"spacing": h, "horizon": m * h}
        data["precision"] = precision
        data["time"] = {k: v for k, v in data["time"].items() if k != "dt"}
        est = estimate_size(pf.Scene.from_dict(data))
        done = subprocess.run(
            [sys.executable, "-c", _CHILD, name, str(h), str(m), precision],
            check=True,
            capture_output=True,
            text=True,
            env={**os.environ, "PDFRAC_MEMORY_BYTES": "1e15"},
        )
        peak = int(done.stdout.split()[-1])
        row = dict(case=(name, h, m, precision), nodes=est["nodes"], offsets=est["offsets"])
        row.update(peak_bytes=peak, estimate_bytes=est["peak_bytes"])
        rows.append(row)
        out(
            f"  {name:15s} h = {h:g} m = {m:g} {precision}: {est['nodes']:>7d} nodes, "
            f"{est['offsets']:3d} half offsets: peak {peak / 2**20:6.0f} MiB, estimate "
            f"{est['peak_bytes'] / 2**20:6.0f} MiB ({100 * (est['peak_bytes'] / peak - 1):+.0f}%)"
        )
    return rows
