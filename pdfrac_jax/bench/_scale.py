"""`pdfrac bench --scale`: time and peak memory per step as the grid grows, and the grid
split over 2 (host-platform) devices by shard_map against XLA's own partitioner."""

import os

from .._child import run_child

# One child per row: its peak RSS is the row's, and its device count is set before JAX starts.
_CHILD = r"""
import json, resource, sys, time
import jax, numpy as np
from pdfrac_jax.bench import paper_like_scene
from pdfrac_jax._stepper import advance
from pdfrac_jax._sharding import advance_sharded, grid_mesh, place_on_grid
nx, ny, devices, steps = (int(sys.argv[i]) for i in (1, 2, 3, 5))
mode = sys.argv[4]
setup = paper_like_scene(nx, ny, "float32").build()
sim, state = setup.simulation, setup.state
if devices > 1:
    mesh = grid_mesh(devices)
    sim, state = (place_on_grid(t, mesh, sim.lattice.shape) for t in (sim, state))
run = (lambda s: advance_sharded(sim, s, steps, mesh=mesh)) if mode == "shard_map" else (
    lambda s: advance(sim, s, steps))
state = jax.block_until_ready(run(state))
times = []
for _ in range(3):
    t0 = time.perf_counter()
    state = jax.block_until_ready(run(state))
    times.append((time.perf_counter() - t0) / steps)
print("RESULT " + json.dumps(dict(
    ms=1e3 * float(np.median(times)), u_sum=float(np.asarray(state.u, np.float64).sum()),
    state_bytes=sum(x.nbytes for x in jax.tree_util.tree_leaves(state)),
    peak_rss=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)))
"""

SCALE_GRIDS = ((480, 240), (960, 480), (1920, 960), (3840, 1920), (4480, 2240))
SPLIT_GRIDS = ((480, 240), (960, 480))


def _row(nx, ny, devices=1, mode="single", steps=10):
    env = dict(os.environ)
    if devices > 1:
        env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={devices}"
    return run_child(
        _CHILD, (nx, ny, devices, mode, steps), what=f"bench --scale {nx}x{ny}", env=env
    )


def bench_scale(grids=SCALE_GRIDS, split_grids=SPLIT_GRIDS, stream=None) -> list[dict]:
    """Rows {grid, nodes, devices, mode, ms, ns_per_node, peak_rss, state_bytes, u_sum}:
    float32 paper-like plates (eps = 3h), median of 3 x 10 steps after compilation."""

    def out(line):
        print(line, file=stream, flush=True)

    rows = []
    out(
        f"{'grid':>12s} {'nodes':>10s} {'devices':>7s} {'mode':>9s} {'ms/step':>9s} "
        f"{'ns/node':>8s} {'peak RSS':>9s} {'state':>9s}"
    )
    plan = [(g, 1, "single") for g in grids]
    plan += [(g, 2, m) for g in split_grids for m in ("shard_map", "gspmd")]
    for (nx, ny), devices, mode in plan:
        r = _row(nx, ny, devices, mode)
        r.update(
            grid=f"{nx}x{ny}",
            nodes=nx * ny,
            devices=devices,
            mode=mode,
            ns_per_node=1e6 * r["ms"] / (nx * ny),
        )
        rows.append(r)
        out(
            f"{r['grid']:>12s} {nx * ny:10d} {devices:7d} {mode:>9s} {r['ms']:9.2f} "
            f"{r['ns_per_node']:8.1f} {r['peak_rss'] / 2**30:8.2f}G "
            f"{r['state_bytes'] / 2**20:8.1f}M   (sum u = {r['u_sum']:.9g})"
        )
    return rows
