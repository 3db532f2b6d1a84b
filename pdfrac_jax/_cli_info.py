"""`pdfrac info`: a scene's size, memory, time step or load times, and measured cost."""

from ._cli_common import _enable_precision
from ._cli_sweep import sweep_info


def _cmd_info(args) -> int:
    from ._jobs import describe

    if args.vary:
        return sweep_info(args)
    scene = _enable_precision(args.scene)
    info = describe(scene, timing_steps=0 if args.no_timing else 20)
    print(f"scene:            {info['title']}")
    print(
        f"grid:             {' x '.join(map(str, info['grid']))} "
        f"(m = eps/h = {info['horizon_ratio']:.3g}, {info['offsets']} half offsets)"
    )
    print(f"material nodes:   {info['nodes']}")
    print(f"intact bonds:     {info['bonds']} (unordered, at t = 0)")
    print(
        f"memory:           state {info['state_bytes'] / 2**20:.1f} MiB + static "
        f"{info['static_bytes'] / 2**20:.1f} MiB ({info['bytes_per_node']:.0f} B/node)"
    )
    if "estimated_peak_bytes" in info and "load_times" not in info:
        print(
            f"estimated peak:   {info['estimated_peak_bytes'] / 2**20:.0f} MiB for `pdfrac run` "
            f"(compiling the step ~{info['estimated_compile_s']:.1f} s)"
        )
    if "load_times" in info:
        return _print_quasi_static_info(info)
    print(
        f"dt:               {info['dt']:.4g} s (stability limit {info['dt_limit']:.4g} s, "
        f"{100 * info['dt'] / info['dt_limit']:.0f}%)"
    )
    print(f"steps:            {info['n_steps']}")
    for line in info["conditions"]:
        print(f"condition:        {line}")
    if "ms_per_step" in info:
        print(f"compile:          {info['compile_s']:.2f} s (20 steps)")
        print(f"time per step:    {info['ms_per_step']:.2f} ms")
        print(f"estimated run:    {info['estimated_run_s']:.1f} s (without saves)")
        print(
            "what the run is made of (measured on this grid; the step's parts as increments"
            " between whole compiled variants, timed in alternation: XLA fuses each variant"
            " anew, so an increment can be negative):"
        )
        print(f"  {'piece':24s} {'ms':>9s} {'x calls':>8s} {'= s/run':>8s}  what")
        for r in info["pieces"]:
            print(
                f"  {r['piece']:24s} {r['ms']:9.3f} {r['calls']:8d} {r['run_s']:8.2f}  {r['what']}"
            )
    return 0


def _print_quasi_static_info(info) -> int:
    times = info["load_times"]
    print(
        f"quasi-static:     {len(times)} equilibria at load times {times[0]:.4g}..{times[-1]:.4g} s"
        " (bonds break between them)"
    )
    for line in info["conditions"]:
        print(f"condition:        {line}")
    if "s_per_load_step" in info:
        print(f"compile:          {info['compile_s']:.2f} s (the first load time's equilibrium)")
        print(
            f"time per load:    {info['s_per_load_step']:.3f} s ({info['newton_steps']} Newton "
            "step(s), the second load time from the first; rounds that break bonds add solves)"
        )
        print(f"estimated run:    {info['estimated_run_s']:.1f} s (without breaking rounds)")
    return 0
