"""MkDocs hooks: the pages that are generated from the code, so that they cannot drift.

A page marks where generated text goes with an HTML comment on a line of its own:
  <!-- scene keys -->            every section and key of the scene schema
  <!-- bad inputs -->            every bad input tried and the line it gets (tests/bad_inputs.py)
  <!-- api: MODULE -->           an API entry for every public name of MODULE
"""

import importlib
import inspect
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
MARK = re.compile(r"^<!-- (scene keys|bad inputs|api: [\w.]+) -->$", re.M)


# What a reader of a tier's page looks for first; the other names follow alphabetically.
FIRST = {
    "pdfrac_jax": (
        "Scene",
        "load_scene",
        "Setup",
        "solve",
        "SaveAt",
        "Solution",
        "read_run",
        "observe",
        "ReversibleAdjoint",
        "Sweep",
        "solve_sweep",
        "SweepSolution",
        "read_sweep",
        "SweepData",
        "run_scene",
        "describe",
        "Simulation",
        "State",
        "step",
        "advance",
        "initial_state",
        "energies",
        "compute_frame",
        "stable_time_step",
    ),
    "pdfrac_jax.scene": ("Scene", "load_scene", "builtin_scene_text", "scene_sections"),
}


def public_names(module_name: str) -> list[str]:
    """The public names of a tier (its subpackages left out: each has its own page)."""
    module = importlib.import_module(module_name)
    names = getattr(module, "__all__", None) or [n for n in vars(module) if not n.startswith("_")]
    names = [n for n in names if not inspect.ismodule(getattr(module, n))]
    first = [n for n in FIRST.get(module_name, ()) if n in names]
    return first + sorted((n for n in names if n not in first), key=str.lower)


def _scene_keys() -> str:
    from pdfrac_jax.scene import scene_sections

    out = []
    for section in scene_sections():
        out += [f"## `{section.header}`", "", section.doc, ""]
        out += ["| key | expects | default |", "|---|---|---|"]
        for key in section.keys:
            default = (
                "**required**" if key.required else (f"`{key.default}`" if key.default else "")
            )
            out.append(f"| `{key.name}` | {key.expects} | {default} |")
        out.append("")
    return "\n".join(out)


def _bad_inputs() -> str:
    sys.path.insert(0, str(ROOT / "tests"))
    try:
        import bad_inputs
    finally:
        sys.path.pop(0)
    return bad_inputs.markdown_table()


def _api(module_name: str) -> str:
    return "\n\n".join(f"::: {module_name}.{name}" for name in public_names(module_name))


def on_page_markdown(markdown, page, config, files):
    def expand(match):
        what = match.group(1)
        if what == "scene keys":
            return _scene_keys()
        if what == "bad inputs":
            return _bad_inputs()
        return _api(what.split(": ", 1)[1])

    return MARK.sub(expand, markdown)
