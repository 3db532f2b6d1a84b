"""`pdfrac bench --paper-run`: the default scene end to end, cold, in fresh processes."""

import time

import numpy as np


def bench_paper_run(repeats: int = 1, out=print) -> list[dict]:
    """The built-in default scene (the paper's 0.3e9 plate, 1800 steps) end to end, cold.

    Three variants: its default saves (u, damage, W, Z every 50 us, damage every 5 us;
    every frame flushed to disk as written), the paper's 19 frames only, and the default
    saves with a restart point (the full state) at every chunk boundary instead of every
    30 s. Each run is in a fresh process (nothing compiled, no persistent cache), timed
    as the solver's wall time (compile included) and as the whole `pdfrac run` command
    (imports, scene, initial state, HDF5 writing).
    """
    import os
    import subprocess
    import sys
    import tempfile

    import h5py

    from ..scene import Scene, load_scene

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        full = load_scene().to_dict()
        frames_only = dict(full)
        frames_only["output"] = {k: v for k, v in full["output"].items() if k != "extra"}
        frames_toml = os.path.join(tmp, "frames.toml")
        with open(frames_toml, "w") as f:
            f.write(Scene.from_dict(frames_only).to_toml())
        variants = {
            "default saves": [],
            "19 frames only": [frames_toml],
            "restart/chunk": ["--restart-every", "0"],
        }
        out(f"paper run (default scene, cold, fresh process each, {repeats} run(s) each):")
        for _ in range(repeats):  # the variants in alternation: robust to a noisy machine
            for name, extra in variants.items():
                h5 = os.path.join(tmp, "run.h5")
                cmd = [sys.executable, "-m", "pdfrac_jax.cli", "run", "-q", "-o", h5]
                cmd += ["--overwrite", "--compile-cache", "off", *extra]
                t0 = time.perf_counter()
                subprocess.run(cmd, check=True, capture_output=True)
                command_s = time.perf_counter() - t0
                with h5py.File(h5) as f:
                    solve_s = float(f.attrs["wall_time_s"])
                    compile_s = float(f.attrs["compile_time_s"])
                    n_frames = int(f["time"].shape[0])
                row = dict(
                    variant=name,
                    frames=n_frames,
                    solve_s=solve_s,
                    compile_s=compile_s,
                    command_s=command_s,
                )
                rows.append(row)
                out(
                    f"  {name:15s} {n_frames:4d} frames: solver {solve_s:6.2f} s (step "
                    f"compilation {compile_s:4.2f} s), whole command {command_s:6.2f} s"
                )
    if repeats > 1:
        out("medians:")
        for name in variants:
            mine = [r for r in rows if r["variant"] == name]
            solve = float(np.median([r["solve_s"] for r in mine]))
            command = float(np.median([r["command_s"] for r in mine]))
            out(f"  {name:15s} solver {solve:6.2f} s, whole command {command:6.2f} s")
    return rows
