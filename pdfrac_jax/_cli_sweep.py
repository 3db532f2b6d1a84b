"""`pdfrac sweep` and `pdfrac info --vary`: members of a scene run as vmapped batches."""

import sys

from ._cli_common import _default_compile_cache, _enable_compile_cache, _enable_precision
from ._errors import RunInterrupted, SceneError


def sweep_info(args) -> int:
    from ._sweep._describe import describe_sweep

    scene, sweep = _sweep_from_args(args)
    info = describe_sweep(
        sweep, batch_size=args.batch, devices=args.devices, timing_steps=0 if args.no_timing else 20
    )
    print(f"scene:            {scene.title}")
    print(f"members:          {info['n_members']} over {', '.join(sweep.parameters)}")
    print(f"varied arrays:    {', '.join(info['varied']) or 'none'}")
    print(
        f"batches:          {info['n_batches']} of up to {info['batch_size']} members "
        f"({info['devices']} device(s))"
    )
    print(
        f"estimated memory: {info['batch_bytes'] / 2**20:.0f} MiB per batch "
        f"({info['member_bytes'] / 2**20:.1f} MiB per member + base)"
    )
    print(f"steps:            {info['n_steps']} (dt = {info['dt']:.4g} s, shared by the members)")
    if "member_ms_per_step" in info:
        print(f"compile:          {info['compile_s']:.2f} s (one batch, 20 steps)")
        print(f"time per step:    {info['member_ms_per_step']:.3f} ms per member in a batch")
        print(f"estimated sweep:  {info['estimated_s']:.1f} s (without saves)")
    return 0


def _sweep_from_args(args):
    from ._sweep import Sweep, parse_vary

    vary = {}
    for option in args.vary:
        key, values = parse_vary(option)
        if key in vary:
            raise SceneError(f"--vary {key} is given twice; list all its values in one --vary.")
        vary[key] = values
    scene = _enable_precision(args.scene)
    return scene, Sweep.from_scene(scene, vary, zipped=args.zip)


def _cmd_sweep(args) -> int:
    from ._runfile import check_output
    from ._sweep import solve_sweep

    _enable_compile_cache(args.compile_cache)
    if args.resume:
        if args.scene or args.vary or args.output or args.overwrite or args.zip:
            raise SceneError(
                "--resume SWEEP.h5 continues that sweep with its own scene and members; give "
                "no scene, --vary, --zip, -o or --overwrite with it."
            )
        output = args.resume
        check_output(output, resume=True)
        scene, sweep = _sweep_from_file(output)
    else:
        if not args.vary:
            raise SceneError("pdfrac sweep needs --vary KEY=VALUES (or --resume SWEEP.h5).")
        output = args.output or "pdfrac_sweep.h5"
        check_output(output, overwrite=args.overwrite)  # before any build or compile
        scene, sweep = _sweep_from_args(args)
    keys = ", ".join(sweep.parameters)
    verb = "resuming" if args.resume else "sweep"
    print(
        f"pdfrac {verb}: {scene.title or args.scene or 'default scene'}: {sweep.n_members} "
        f"members over {keys} -> {output}",
        file=sys.stderr,
    )
    try:
        sol = solve_sweep(
            sweep,
            output=output,
            overwrite=args.overwrite,
            resume=bool(args.resume),
            restart_every=args.restart_every,
            batch_size=args.batch,
            devices=args.devices,
            progress=not args.quiet,
            csv=args.csv,
        )
    except RunInterrupted as exc:
        print(f"pdfrac: {exc}; continue with: pdfrac sweep --resume {output}", file=sys.stderr)
        return 130 if exc.signal_name == "SIGINT" else 143
    bad = [f"member {i}: {s}" for i, s in enumerate(sol.status) if s != "completed"]
    for line in bad:
        print(f"  flagged: {line}", file=sys.stderr)
    csv = args.csv or output.rsplit(".", 1)[0] + ".csv"
    print(
        f"done: {sweep.n_members} members in {len(sol.batches)} batch(es), {sol.wall_time:.2f} s "
        f"wall ({sol.compile_time:.2f} s in calls that compiled), {sol.member_ms_per_step:.3f} "
        f"ms/step per member steady; {len(bad)} flagged; summary in {csv}",
        file=sys.stderr,
    )
    return 0


def _sweep_from_file(path: str):
    """The scene and members of the sweep in file `path` (its base scene and each
    member's values, zipped)."""
    from ._sweep import Sweep, read_sweep
    from .scene import Scene

    data = read_sweep(path)
    text = data.scene_toml
    if not text or not all(data.scenes):
        raise SceneError(
            f"--resume {path!r}: its members were made in Python (no scene in the file); "
            "resume it with solve_sweep(sweep, output=..., resume=True)."
        )
    scene = _enable_precision(Scene.from_toml(text))
    vary = {key: values.tolist() for key, values in data.parameters.items()}
    return scene, Sweep.from_scene(scene, vary, zipped=True)


def add_sweep_options(p, *, info: bool) -> None:
    p.add_argument(
        "--vary",
        action="append",
        default=[],
        metavar="KEY=VALUES",
        help="a scene key and its values: a,b,c or start:stop:count (e.g. "
        "load.0.force.1=0.2e9:0.3e9:5); several --vary make a grid of members"
        + (" (info: estimate the sweep)" if info else ""),
    )
    p.add_argument(
        "--zip", action="store_true", help="pair the i-th values of every --vary (not a grid)"
    )
    p.add_argument("--batch", type=int, help="members per compiled batch (default: what fits)")
    p.add_argument("--devices", type=int, help="split each batch's members over N devices")


def add_sweep_parser(sub) -> None:
    """The `pdfrac sweep` subcommand."""
    p = sub.add_parser(
        "sweep",
        help="run members of a scene with varied keys as vmapped batches (HDF5 + CSV summary)",
    )
    p.add_argument("scene", nargs="?", help="built-in scene name or TOML file")
    add_sweep_options(p, info=False)
    p.add_argument("-o", "--output", help="HDF5 sweep file (default pdfrac_sweep.h5)")
    p.add_argument("--csv", help="summary table (default: the output's name with .csv)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    p.add_argument(
        "--overwrite", action="store_true", help="replace an existing sweep file and its CSV"
    )
    p.add_argument(
        "--resume",
        metavar="SWEEP.h5",
        help="continue an interrupted sweep from its newest restart point (bit-identical)",
    )
    p.add_argument(
        "--restart-every",
        type=float,
        default=30.0,
        metavar="SECONDS",
        help="wall-clock seconds between restart points (default 30)",
    )
    p.add_argument(
        "--compile-cache",
        default=_default_compile_cache(),
        metavar="DIR",
        help="persistent XLA compilation cache, 'off' for none",
    )
    p.set_defaults(func=_cmd_sweep)
