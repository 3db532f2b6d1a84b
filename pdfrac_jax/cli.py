"""The `pdfrac` command: run a scene, or describe its size and cost."""

import argparse
import os
import sys
import warnings

import jax
import numpy as np

from ._cli_common import _default_compile_cache, _enable_compile_cache, _enable_precision
from ._cli_info import _cmd_info
from ._cli_sweep import add_sweep_options, add_sweep_parser
from ._device import peak_memory
from ._errors import RunFileError, RunInterrupted, SceneError, SimulationError


def _cmd_run(args) -> int:
    from ._jobs import run_scene
    from ._runfile import check_output, read_scene_toml
    from .scene import Scene

    _enable_compile_cache(args.compile_cache)
    if args.resume:
        if args.scene or args.output or args.overwrite:
            raise SceneError(
                "--resume RUN.h5 continues that run with its own scene; give no "
                "scene, -o or --overwrite with it."
            )
        output = args.resume
        check_output(output, resume=True)
        scene = _enable_precision(Scene.from_toml(read_scene_toml(output)))
    else:
        output = args.output or "pdfrac_out.h5"
        check_output(output, overwrite=args.overwrite)  # before any build or compile
        scene = _enable_precision(args.scene)
        if args.preset:
            from .scene import apply_preset

            scene = apply_preset(scene, args.preset)
    what = scene.title or args.scene or "default scene"
    verb = "resuming" if args.resume else "run"
    print(f"pdfrac {verb}: {what} -> {output}", file=sys.stderr)
    try:
        sol = run_scene(
            scene,
            output,
            progress=not args.quiet,
            overwrite=args.overwrite,
            resume=bool(args.resume),
            restart_every=args.restart_every,
            devices=args.devices,
        )
    except RunInterrupted as exc:
        print(f"pdfrac: {exc}; continue with: pdfrac run --resume {output}", file=sys.stderr)
        return 130 if exc.signal_name == "SIGINT" else 143
    if hasattr(sol, "unstable"):  # a quasi-static scene's record
        unstable = np.asarray(sol.times)[np.asarray(sol.unstable)]
        print(
            f"done: {len(sol.times)} load times in {sol.wall_time:.2f} s wall, "
            f"{int(np.sum(sol.newton_steps))} Newton steps, {int(np.sum(sol.broken))} bonds "
            f"broken{f', unstable at t = {unstable.tolist()} s' if len(unstable) else ''}; "
            f"load-displacement curve in {output}",
            file=sys.stderr,
        )
        return 0
    n = int(sol.state.step)
    steady = (
        f"{sol.ms_per_step:.2f} ms/step steady"
        if np.isfinite(sol.ms_per_step)
        else "too few chunks for a steady ms/step"
    )
    peak, what = peak_memory()
    print(
        f"done: {n} steps in {sol.wall_time:.2f} s wall ({sol.compile_time:.2f} s in chunks that "
        f"compiled), {steady}, {what} {peak / 2**20:.0f} MiB; frames in {output}",
        file=sys.stderr,
    )
    return 0


def _cmd_calibrate(args) -> int:
    # Calibration is cheap and wants float64 to resolve 1e-4 relative targets.
    jax.config.update("jax_enable_x64", True)
    import tomllib

    from .calibrate import CalibrationTarget, run_calibration, run_inverse_job

    try:
        with open(args.target, "rb") as f:
            inverse = "inverse" in tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError):
        inverse = False  # CalibrationTarget.from_toml says what is wrong
    if inverse:
        print(run_inverse_job(args.target))
        return 0

    target = CalibrationTarget.from_toml(args.target)
    result, fragment, report = run_calibration(target)
    out = args.output or os.path.splitext(args.target)[0] + "_fit.toml"
    with open(out, "w") as f:
        f.write(fragment)
    with open(os.path.splitext(out)[0] + "_report.txt", "w") as f:
        f.write(report + "\n")
    print(report)
    print(f"scene fragment: {out}")
    return 0


def _cmd_bench(args) -> int:
    from .bench import (
        bench,
        bench_bond_counts,
        bench_chunks,
        bench_gradient,
        bench_memory,
        bench_paper_run,
        bench_scale,
        bench_stencil,
        bench_sweep,
    )

    def given(value, default):  # the option, or this mode's own default
        return default if value is None else value

    if args.stencil:
        bench_stencil(steps=given(args.steps, 10))
        return 0
    if args.bond_counts:
        bench_bond_counts(rounds=given(args.repeats, 3), steps=given(args.steps, 20))
        return 0
    if args.scale:
        bench_scale()
        return 0

    if args.sweep:
        bench_sweep(repeats=given(args.repeats, 5))
        return 0
    if args.gradient:
        bench_gradient(precisions=tuple(args.precisions.split(",")), repeats=given(args.repeats, 5))
        return 0
    if args.memory:
        bench_memory()
        return 0
    if args.chunk_sweep:
        bench_chunks()
        return 0
    if args.paper_run:
        bench_paper_run(repeats=given(args.repeats, 5))
        return 0
    bench(
        grids=tuple(args.grids.split(",")),
        precisions=tuple(args.precisions.split(",")),
        steps=given(args.steps, 50),
        repeats=given(args.repeats, 5),
    )
    return 0


def _cmd_study(args) -> int:
    from .study import accuracy_study

    jax.config.update("jax_enable_x64", True)  # the symbol's wave errors in float64
    out = args.output or "pdfrac_study"
    accuracy_study(quick=args.quick, out_dir=out)
    print(f"table: {out}/accuracy.csv, plot: {out}/accuracy.png", file=sys.stderr)
    return 0


def _cmd_figures(args) -> int:
    from .analysis import parse_slice, summary_lines, write_figures

    out_dir = args.output or os.path.splitext(args.run)[0] + "_figures"
    times = [float(t) for t in args.times.split(",")] if args.times else None
    try:
        slices = [parse_slice(text) for text in args.slice or ()]
    except ValueError as exc:
        raise RunFileError(str(exc)) from None
    result = write_figures(args.run, out_dir, contour_times=times, slices=slices)
    for line in summary_lines(result):
        print(line)
    for reason in result["skipped"]:
        print(f"skipped {reason}")
    print(f"wrote {len(result['written'])} figures to {out_dir}/")
    return 0


def _cmd_scene(args) -> int:
    from .scene import BUILTIN_SCENES, builtin_scene_text, load_scene

    if args.name is None:
        for name in BUILTIN_SCENES:
            print(f"{name:16s} {load_scene(name).title}")
        return 0
    sys.stdout.write(builtin_scene_text(args.name))
    return 0


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    print(f"pdfrac: warning: {message}", file=sys.stderr)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="pdfrac", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run", help="run a scene (default: the paper's branching plate)")
    p.add_argument("scene", nargs="?", help="built-in scene name or TOML file")
    p.add_argument("-o", "--output", help="HDF5 output file (default pdfrac_out.h5)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress line")
    p.add_argument(
        "--overwrite", action="store_true", help="replace an existing run file (only an HDF5 one)"
    )
    p.add_argument(
        "--resume",
        metavar="RUN.h5",
        help="continue an interrupted or killed run from its last restart point",
    )
    p.add_argument(
        "--restart-every",
        type=float,
        default=30.0,
        metavar="SECONDS",
        help="wall-clock seconds between restart points in the run file (default 30)",
    )
    p.add_argument(
        "--devices",
        type=int,
        metavar="N",
        help="split the grid along x over N devices (shard_map with a halo exchange)",
    )
    p.add_argument(
        "--preset",
        choices=["fast", "default", "accurate"],
        help="speed/accuracy preset: grid spacing x2 / x1 / x0.5 (README, What accuracy costs)",
    )
    p.add_argument(
        "--compile-cache",
        default=_default_compile_cache(),
        metavar="DIR",
        help="persistent XLA compilation cache, 'off' for none (default $PDFRAC_COMPILE_CACHE "
        "or ~/.cache/pdfrac_jax/xla)",
    )
    p.set_defaults(func=_cmd_run)
    p = sub.add_parser(
        "scene", help="list the built-in scenes, or print one as TOML to edit (> my.toml)"
    )
    p.add_argument("name", nargs="?", help="a built-in scene")
    p.set_defaults(func=_cmd_scene)
    p = sub.add_parser("info", help="nodes, bonds, memory, dt limit, estimated run time")
    p.add_argument("scene", nargs="?", help="built-in scene name or TOML file")
    p.add_argument("--no-timing", action="store_true", help="skip the 20-step timing")
    add_sweep_options(p, info=True)
    p.set_defaults(func=_cmd_info)
    add_sweep_parser(sub)
    p = sub.add_parser(
        "calibrate",
        help="fit C, beta and J to a material on a lattice; or, for a job with an [inverse] "
        "table, C, beta and the load amplitude to an observed record",
    )
    p.add_argument("target", help="calibration target TOML (see calibration/)")
    p.add_argument("-o", "--output", help="scene fragment to write (default TARGET_fit.toml)")
    p.set_defaults(func=_cmd_calibrate)
    p = sub.add_parser("bench", help="time the full step (JAX vs a NumPy baseline)")
    p.add_argument("--grids", default="30k,115k,460k", help="any of 30k, 115k, 460k")
    p.add_argument("--precisions", default="float32,float64")
    p.add_argument(
        "--steps",
        type=int,
        help="steps per timed scan chunk (50; 10 with --stencil, 20 with --bond-counts)",
    )
    p.add_argument("--repeats", type=int, help="rounds (5; 3 with --bond-counts)")
    p.add_argument(
        "--chunk-sweep",
        action="store_true",
        help="instead: ms/step vs scan chunk length, with and without donation",
    )
    p.add_argument(
        "--gradient",
        action="store_true",
        help="instead: time and memory of reverse mode through observe against the forward run",
    )
    p.add_argument(
        "--memory",
        action="store_true",
        help="instead: peak memory of runs against the estimate checked before a build",
    )
    p.add_argument(
        "--stencil",
        action="store_true",
        help="instead: compile time and ms/step as the horizon grows (2D m = 3..10, 3D m = 2..5)",
    )
    p.add_argument(
        "--bond-counts",
        action="store_true",
        help="instead: ns a bond of 2D and 3D grids of equal bond counts (m = 3), alternated",
    )
    p.add_argument(
        "--scale",
        action="store_true",
        help="instead: ms/step and peak memory up to 10 M nodes; the grid split over 2 devices",
    )
    p.add_argument(
        "--sweep",
        action="store_true",
        help="instead: N vmapped sweep members against N runs one by one (N = 2..16)",
    )
    p.add_argument(
        "--paper-run",
        action="store_true",
        help="instead: the default scene end to end, cold (--repeats runs of each variant)",
    )
    p.set_defaults(func=_cmd_bench)
    p = sub.add_parser("study", help="studies of the solver: what accuracy costs")
    p.add_argument("what", choices=["accuracy"], help="the study to run")
    p.add_argument("--quick", action="store_true", help="two variants (~2 min) instead of all")
    p.add_argument("-o", "--output", help="folder for the runs, table and plot (pdfrac_study)")
    p.set_defaults(func=_cmd_study)
    p = sub.add_parser("figures", help="the seed's section-9 figures and crack read-outs (PNG)")
    p.add_argument("run", help="HDF5 file written by `pdfrac run`")
    p.add_argument("-o", "--output", help="folder for the PNGs (default RUN_figures/)")
    p.add_argument("--times", help="times (s) for the W and Z contours, e.g. 450e-6,700e-6")
    p.add_argument(
        "--slice",
        action="append",
        metavar="AXIS=POS",
        help="3D runs: a damage slice on the plane AXIS = POS (m), e.g. z=0.01; repeatable "
        "(default: the mid-planes of z, y and x)",
    )
    p.set_defaults(func=_cmd_figures)
    args = parser.parse_args(argv)
    warnings.showwarning = _one_line_warning
    try:
        return args.func(args)
    except (SceneError, SimulationError, RunFileError) as exc:
        print(f"pdfrac: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
