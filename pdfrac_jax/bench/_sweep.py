"""`pdfrac bench --sweep`: N members in one vmapped program against N runs one after
another, per member and step, on the small scene and the paper grid."""

import time

import jax
import numpy as np


def _members(scene, n: int):
    from .._sweep import Sweep

    factors = np.linspace(0.9, 1.1, n)
    forces = [list(load.force) for load in scene.load]
    vary = {
        f"load.{i}.force.{c}": [f * forces[i][c] for f in factors]
        for i in range(len(forces))
        for c in range(len(forces[i]))
        if forces[i][c] != 0
    }
    return Sweep.from_scene(scene, vary, zipped=True)


def bench_sweep(
    scenes=("small", "paper_branching"),
    sizes=(2, 4, 8, 16),
    steps: int = 50,
    repeats: int = 5,
    stream=None,
) -> list[dict]:
    """Median wall time per member and step: vmapped batch vs the members run one by one
    (each through the compiled single-run scan), alternated `repeats` times.

    Returns:
        Rows {scene, n, single_ms, batch_ms, ratio} (ms per member-step; ratio =
        batch / single, below 1 when the batch is cheaper per member).
    """
    from .._stepper import advance
    from .._sweep._programs import batch_advance
    from ..scene import load_scene

    def out(line):
        print(line, file=stream, flush=True)

    out(
        f"sweep throughput, {steps} steps per call, median of {repeats} alternations, "
        f"{jax.device_count()} device(s), {jax.default_backend()}"
    )
    out(f"{'scene':16s} {'N':>3s} {'single ms/member-step':>22s} {'vmapped':>10s} {'ratio':>7s}")
    rows = []
    for name in scenes:
        scene = load_scene(name)
        for n in sizes:
            sweep = _members(scene, n)
            setups = [sweep.member_setup(i) for i in range(n)]
            sims = [s.simulation for s in setups]
            states = [s.state for s in setups]
            jax.block_until_ready(advance(sims[0], states[0], steps))  # compile
            jax.block_until_ready(batch_advance(sweep.varied, sweep.shared, sweep.states, steps))
            single, batch = [], []
            for _ in range(repeats):
                t0 = time.perf_counter()
                for sim, st in zip(sims, states, strict=True):
                    jax.block_until_ready(advance(sim, st, steps))
                single.append((time.perf_counter() - t0) / (n * steps))
                t0 = time.perf_counter()
                jax.block_until_ready(
                    batch_advance(sweep.varied, sweep.shared, sweep.states, steps)
                )
                batch.append((time.perf_counter() - t0) / (n * steps))
            s_ms, b_ms = 1e3 * float(np.median(single)), 1e3 * float(np.median(batch))
            rows.append(dict(scene=name, n=n, single_ms=s_ms, batch_ms=b_ms, ratio=b_ms / s_ms))
            out(f"{name:16s} {n:3d} {s_ms:22.3f} {b_ms:10.3f} {b_ms / s_ms:7.2f}")
    return rows
