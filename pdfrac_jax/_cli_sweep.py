"""`pdfrac sweep` and `pdfrac info --vary`: members of a scene run as vmapped batches."""

import sys

from ._cli_common import _default_compile_cache, _enable_compile_cache, _enable_precision
from ._errors import SceneError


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
    output = args.output or "pdfrac_sweep.h5"
    check_output(output, overwrite=args.overwrite, resumable=False)  # before any build or compile
    scene, sweep = _sweep_from_args(args)
    keys = ", ".join(sweep.parameters)
    print(
        f"pdfrac sweep: {scene.title or args.scene or 'default scene'}: {sweep.n_members} "
        f"members over {keys} -> {output}",
        file=sys.stderr,
    )
    sol = solve_sweep(
        sweep,
        output=output,
        overwrite=args.overwrite,
        batch_size=args.batch,
        devices=args.devices,
        progress=not args.quiet,
        csv=args.csv,
    )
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


def add_sweep_options(p, *, required: bool) -> None:
    p.add_argument(
        "--vary",
        action="append",
        default=[],
        required=required,
        metavar="KEY=VALUES",
        help="a scene key and its values: a,b,c or start:stop:count (e.g. "
        "load.0.force.1=0.2e9:0.3e9:5); several --vary make a grid of members"
        + ("" if required else " (info: estimate the sweep)"),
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
    add_sweep_options(p, required=True)
    p.add_argument("-o", "--output", help="HDF5 sweep file (default pdfrac_sweep.h5)")
    p.add_argument("--csv", help="summary table (default: the output's name with .csv)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    p.add_argument(
        "--overwrite", action="store_true", help="replace an existing sweep file and its CSV"
    )
    p.add_argument(
        "--compile-cache",
        default=_default_compile_cache(),
        metavar="DIR",
        help="persistent XLA compilation cache, 'off' for none",
    )
    p.set_defaults(func=_cmd_sweep)
