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

# Run in a fresh process: the scene given as TOML text, 200 steps through `solve`;
# prints its peak RSS in bytes.
_CHILD = """
import resource, sys, jax
import pdfrac_jax as pf
scene = pf.Scene.from_toml(sys.argv[1])
if scene.precision == "float64":
    jax.config.update("jax_enable_x64", True)
setup = scene.build()
pf.solve(setup, n_steps=min(setup.n_steps, 200))
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)
"""


def _variant(name, h, m, precision):
    """The built-in scene at spacing h and horizon m h (dt chosen by the scene)."""
    import pdfrac_jax as pf

    data = pf.load_scene(name).to_dict()
    data["grid"] = {"spacing": h, "horizon": m * h}
    data["precision"] = precision
    data["time"] = {k: v for k, v in data["time"].items() if k != "dt"}
    return pf.Scene.from_dict(data)


def bench_memory(out=print) -> list[dict]:
    """Peak RSS of 200-step runs against the size estimate, one fresh process each."""
    from pdfrac_jax.scene import estimate_size

    rows = []
    out("peak memory of 200-step runs (fresh process each) against the estimate:")
    for name, h, m, precision in CASES:
        scene = _variant(name, h, m, precision)
        est = estimate_size(scene)
        done = subprocess.run(
            [sys.executable, "-c", _CHILD, scene.to_toml()],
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
