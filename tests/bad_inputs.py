"""The bad inputs a user can give, and the one-line message each must get.

Used by tests/test_bad_inputs.py, and by the documentation site, whose page "What a bad
input gets" is this table as the code says it when the site is built (`python
tests/bad_inputs.py` prints it).
Each case: (what was tried, how, expected message pattern). "how" is either a change to
the small built-in scene ({dotted key: value}, None deletes) that `Scene.from_dict(...)
.build()` must refuse with SceneError, or a `pdfrac` command line (with {tmp} for a
scratch folder, {scene} for a valid scene file, {run} for a finished run file) that must
exit 2 with "pdfrac: error: <message>" as its only line.
"""

import contextlib
import copy
import io
import os
import pathlib
import sys
import tomllib

NAN, INF = float("nan"), float("inf")
# The small scene's plate made a 3D block, its 2D pre-crack taken away.
BLOCK = {
    "body.lower": [0.0, 0.0, 0.0],
    "body.upper": [0.2, 0.1, 0.02],
    "precrack.0.start": None,
    "precrack.0.end": None,
}

SCENE_CASES = [
    ("end = true", {"time.end": True}, r"time.end = true is not a number"),
    ("spacing = true", {"grid.spacing": True}, r"grid.spacing = true is not a number"),
    ('spacing = "0.002"', {"grid.spacing": "0.002"}, r'grid.spacing = "0.002" is not a number'),
    ('energies = "no"', {"output.energies": "no"}, r'output.energies = "no" is not true or false'),
    (
        'allow_unstable_dt = "no"',
        {"time.allow_unstable_dt": "no"},
        r'time.allow_unstable_dt = "no" is not true or false',
    ),
    ('check_every = "10"', {"time.check_every": "10"}, r"time.check_every = \"10\" is not an int"),
    ("check_every = 1.5", {"time.check_every": 1.5}, r"time.check_every = 1.5 is not an integer"),
    ('fields = "damage"', {"output.fields": "damage"}, r"output.fields = \"damage\" is not a list"),
    ('fields = ["damgae"]', {"output.fields": ["damgae"]}, r"Did you mean 'damage'"),
    ("misspelt key", {"material.fracture_enrgy": 135.0}, r"Did you mean 'fracture_energy'"),
    (
        "three influence_exponents",
        {"model.influence_exponents": [1, 2, 3]},
        r"model.influence_exponents = \[1, 2, 3\] is not a list of 2 numbers",
    ),
    ("3-component velocity", {"initial.velocity": [1, 2, 3]}, r"needs 2 components"),
    (
        "displacement gradient 1 x 3",
        {"initial.displacement_gradient": [[1, 2, 3]]},
        r"must be a 2 x 2 matrix",
    ),
    ("NaN in the initial velocity", {"initial.velocity": [NAN, 0.0]}, r"must be finite"),
    (
        "inf in the displacement gradient",
        {"initial.displacement_gradient": [[INF, 0.0], [0.0, 0.0]]},
        r"must be finite",
    ),
    ("negative spacing", {"grid.spacing": -0.002}, r"grid.spacing = -0.002 must be a positive"),
    ("horizon below spacing", {"grid.horizon": 0.001}, r"must exceed grid.spacing"),
    ("force = inf", {"load.0.force": [0.0, INF]}, r"load\[0\].force = .* must be finite"),
    (
        "load region covering no node",
        {"load.0.region": {"shape": "rectangle", "lower": [1.0, 1.0], "upper": [2.0, 2.0]}},
        r"load\[0\].region covers no node of the body",
    ),
    (
        "pre-crack inside a hole",
        {
            "body.subtract": [{"shape": "circle", "center": [0.1, 0.05], "radius": 0.03}],
            "precrack.0.start": [0.09, 0.05],
            "precrack.0.end": [0.11, 0.05],
        },
        r"precrack\[0\] .* lies wholly outside the material",
    ),
    (
        "a 3D body with the 2D pre-crack",
        {"body.lower": [0.0, 0.0, 0.0], "body.upper": [0.2, 0.1, 0.02]},
        r"precrack\[0\] is 2D in a 3D body; in 3D a pre-crack is planar",
    ),
    (
        "a 3D body with 2D load regions",
        {**BLOCK, "precrack.0.lower": [0.0, 0.05, 0.0], "precrack.0.upper": [0.05, 0.05, 0.02]},
        r"load\[0\].region is 2D in a 3D body; give its points 3 coordinates",
    ),
    (
        "pre-crack keys of two kinds",
        {"precrack.0.radius": 0.01},
        r"precrack\[0\].radius does not go with start, end \(a segment\); give the keys",
    ),
    (
        "a cylinder in a 2D body",
        {
            "body.add": [
                {
                    "shape": "cylinder",
                    "center": [0.1, 0.05],
                    "axis": [0, 1],
                    "radius": 0.01,
                    "length": 0.02,
                }
            ]
        },
        r"a cylinder is 3D",
    ),
    (
        "a pre-crack polygon that is not flat",
        {
            **BLOCK,
            "precrack.0.vertices": [
                [0, 0.05, 0],
                [0.05, 0.05, 0],
                [0.05, 0.06, 0.02],
                [0, 0.05, 0.02],
            ],
        },
        r"precrack\[0\].vertices are not in one plane",
    ),
    (
        "a rectangular pre-crack that is not flat",
        {**BLOCK, "precrack.0.lower": [0.0, 0.04, 0.0], "precrack.0.upper": [0.05, 0.05, 0.02]},
        r"precrack\[0\].lower = .* has lower == upper in exactly one coordinate",
    ),
    ("dt above the limit", {"time.dt": 1e-6}, r"time.dt = 1e-06 s exceeds the stability limit"),
    ("end shorter than one step", {"time.end": 1e-16}, r"time.end = 1e-16 s is shorter than one"),
    (
        "a 1e5 x 5e4 grid (spacing = 2e-6)",
        {"grid.spacing": 2e-6, "grid.horizon": 6e-6},
        r"this scene needs about .* GiB .* more than the .* GiB this machine has",
    ),
    (
        "a million frames (every = 1e-6 over 1 s)",
        {"time.end": 1.0, "output.every": 1e-6},
        r"output.every = 1e-06 saves \d+ frames over time.end = 1 s, more than the 100000",
    ),
    (
        "time.end = 1e4 s (2e10 steps)",
        {"time.end": 1e4},
        r"time.end = 10000 s takes \d+ steps of dt = .*, more than the 2147483647",
    ),
    ('precision = "float16"', {"precision": "float16"}, r"precision = 'float16' is not one of"),
    ('degradation = "instant"', {"model.degradation": "instant"}, r"Did you mean 'instant_break'"),
]

# Conditions: prescribed motion, tractions, no-fail regions, parts with a velocity.
GRIP = {"shape": "rectangle", "lower": [0.0, 0.0], "upper": [0.2, 0.006]}
NOWHERE = {"shape": "rectangle", "lower": [1.0, 1.0], "upper": [2.0, 2.0]}
RIGHT = {"shape": "rectangle", "lower": [0.19, 0.0], "upper": [0.2, 0.1]}


def _motion(**keys):
    return [{"region": GRIP, "kind": "velocity", "components": ["y"], "value": [1.0], **keys}]


SCENE_CASES += [
    ('motion kind = "velocty"', {"motion": _motion(kind="velocty")}, r"Did you mean 'velocity'"),
    ("misspelt motion key", {"motion": _motion(relase=1e-5)}, r"Did you mean 'release'"),
    (
        "two values for one held component",
        {"motion": _motion(value=[1.0, 2.0])},
        r"motion\[0\].value = \[1.0, 2.0\] needs one number per held component",
    ),
    (
        'components = ["z"] in 2D',
        {"motion": _motion(components=["z"])},
        r"motion\[0\].components names 'z', which a 2D body does not have",
    ),
    (
        "motion value = NaN",
        {"motion": _motion(value=[NAN])},
        r"motion\[0\].value .* must be finite",
    ),
    (
        "gradient of the wrong shape",
        {"motion": _motion(gradient=[[1.0]])},
        r"motion\[0\].gradient needs one row of 2 numbers",
    ),
    (
        "release = -1e-6",
        {"motion": _motion(release=-1e-6)},
        r"motion\[0\].release = -1e-06 must be a positive time",
    ),
    (
        "pulse that stops before it starts",
        {"motion": _motion(time_function="pulse", start=2e-5, stop=1e-5)},
        r"motion\[0\].stop = 1e-05 must be later than its start = 2e-05",
    ),
    (
        "motion region covering no node",
        {"motion": _motion(region=NOWHERE)},
        r"motion\[0\].region covers no node of the body",
    ),
    (
        "two motions on y of the same nodes",
        {"motion": _motion(name="a") + _motion(name="b", kind="displacement", value=[0.0])},
        r"motion\[1\] \('b'\) and motion\[0\] \('a'\) both hold component y",
    ),
    (
        "two motions with one name",
        {"motion": _motion(name="grip") + _motion(name="grip", components=["x"])},
        r"motion.name / impactor.name = 'grip' is given 2 times",
    ),
    (
        'a name that an unnamed motion takes ("motion1")',
        {"motion": _motion(name="motion1") + _motion(components=["x"])},
        r"motion.name / impactor.name = 'motion1' is given 2 times",
    ),
    (
        "motion with a uniform initial velocity",
        {"motion": _motion(), "initial.velocity": [1.0, 0.0]},
        r"initial.velocity .* cannot be combined with \[\[motion\]\]",
    ),
    (
        "traction without a normal",
        {"traction": [{"region": RIGHT, "traction": [1e6, 0.0]}]},
        r"traction\[0\] is missing required key\(s\): normal",
    ),
    (
        'traction normal = "x"',
        {"traction": [{"region": RIGHT, "traction": [1e6, 0.0], "normal": "x"}]},
        r"traction\[0\].normal = 'x' is not one of",
    ),
    (
        "traction on no boundary facing -x",
        {"traction": [{"region": RIGHT, "traction": [1e6, 0.0], "normal": "-x"}]},
        r"traction\[0\].region holds no boundary of the body facing -x",
    ),
    (
        "traction with 3 components",
        {"traction": [{"region": RIGHT, "traction": [1.0, 0.0, 0.0], "normal": "+x"}]},
        r"traction\[0\].traction = .* needs 2 components",
    ),
    (
        "no-fail region covering no node",
        {"no_fail": [{"region": NOWHERE}]},
        r"no_fail\[0\].region covers no node of the body",
    ),
    (
        "part velocity with 3 components",
        {"initial.parts": [{"region": RIGHT, "velocity": [1.0, 0.0, 0.0]}]},
        r"initial.parts\[0\].velocity = .* needs 2 components",
    ),
    (
        "two parts on the same nodes",
        {"initial.parts": [{"region": RIGHT, "velocity": [1.0, 0.0]}] * 2},
        r"initial.parts\[1\].region overlaps an earlier part",
    ),
]

CLI_CASES = [
    ("missing scene file", ["run", "{tmp}/nope.toml"], r"scene file .* cannot be read"),
    ("binary scene file", ["run", "{tmp}/binary.toml"], r"scene file .* cannot be read"),
    ("scene file is a folder", ["run", "{tmp}/folder.toml"], r"scene file .* cannot be read"),
    ("TOML syntax error", ["run", "{tmp}/broken.toml"], r"scene TOML does not parse"),
    ("unknown built-in scene", ["run", "smal"], r"neither a built-in scene .*Did you mean 'small'"),
    (
        "output in a missing folder",
        ["run", "{scene}", "-o", "{tmp}/missing/run.h5"],
        r"the folder .* does not exist",
    ),
    ("output is a folder", ["run", "{scene}", "-o", "{tmp}/outdir.h5"], r"is a folder"),
    ("output exists", ["run", "{scene}", "-o", "{run}"], r"exists; pass --overwrite"),
    ("output is the scene file", ["run", "{scene}", "-o", "{scene}"], r"does not end in .h5"),
    (
        "--overwrite of a non-HDF5 file",
        ["run", "{scene}", "-o", "{tmp}/notes.h5", "--overwrite"],
        r"is not an HDF5 run file; it is never replaced",
    ),
    ("--resume of a missing file", ["run", "--resume", "{tmp}/gone.h5"], r"no such file"),
    ("--resume of a completed run", ["run", "--resume", "{run}"], r"already complete"),
    ("figures of a non-HDF5 file", ["figures", "{scene}"], r"missing or not an HDF5 file"),
    ("sweep without --vary", ["sweep", "{scene}"], r"needs --vary KEY=VALUES"),
    (
        "sweep --resume with --vary",
        ["sweep", "--resume", "{run}", "--vary", "load.0.force.1=1,2"],
        r"give no scene, --vary",
    ),
    ("sweep --resume of a run file", ["sweep", "--resume", "{run}"], r"not a pdfrac sweep file"),
]


# Inputs that are accepted but said something about: a warning before compiling, or a
# run stopped with the step (changes to the small scene, as above).
WARNING_CASES = [
    ("horizon = 0.1 at spacing = 0.002 (m = 50)", {"grid.horizon": 0.1}, r"3912 half offsets"),
    ("dt that misses the save times", {"time.dt": 3e-7}, r"the steps miss requested times"),
    (
        "preset 'accurate' on a 1.2 mm load band",
        {"preset": "accurate", "load.0.region.lower": [0.0, 0.0988]},
        r"preset 'accurate' changes load\[0\]'s total from",
    ),
]
RUN_CASES = [
    (
        "force = 1e30 (float32)",
        {"load.0.force": [0.0, 1e30], "load.1.force": [0.0, -1e30]},
        r"non-finite energy at step",
    ),
]


def set_key(data: dict, dotted: str, value) -> None:
    keys = dotted.split(".")
    for key in keys[:-1]:
        data = data[int(key)] if key.isdigit() else data.setdefault(key, {})
    last = keys[-1]
    if value is None:
        del data[last]
    else:
        data[int(last) if last.isdigit() else last] = value


def scene_dict(changes: dict) -> dict:
    from pdfrac_jax.scene import builtin_scene_text

    data = copy.deepcopy(tomllib.loads(builtin_scene_text("small")))
    for key, value in changes.items():
        set_key(data, key, value)
    return data


def prepare(tmp: pathlib.Path) -> dict:
    """The files the CLI cases name; returns the placeholders."""
    from pdfrac_jax.cli import main
    from pdfrac_jax.scene import builtin_scene_text

    scene = tmp / "scene.toml"
    short = builtin_scene_text("small").replace("end = 100e-6", "end = 2e-6")
    scene.write_text(short)
    (tmp / "binary.toml").write_bytes(bytes(range(256)))
    (tmp / "folder.toml").mkdir(exist_ok=True)
    (tmp / "outdir.h5").mkdir(exist_ok=True)
    (tmp / "broken.toml").write_text("[grid\nspacing = 1\n")
    (tmp / "notes.h5").write_text("my notes, not a run file\n")
    run = tmp / "done.h5"
    if not run.exists():
        with contextlib.redirect_stderr(io.StringIO()):
            assert main(["run", str(scene), "-o", str(run), "-q", "--compile-cache", "off"]) == 0
    return dict(tmp=str(tmp), scene=str(scene), run=str(run))


def run_cli(argv: list[str], places: dict) -> tuple[int, str]:
    from pdfrac_jax.cli import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main([a.format(**places) for a in argv])
    return rc, err.getvalue()


def scene_message(changes: dict) -> str:
    import pdfrac_jax as pf

    try:
        pf.Scene.from_dict(scene_dict(changes)).build()
    except pf.SceneError as exc:
        return str(exc)
    return "(accepted)"


def warning_message(changes: dict) -> str:
    """The warning a scene gets before it is built (nothing is compiled here)."""
    import warnings

    import pdfrac_jax as pf
    from pdfrac_jax.scene import estimate_size

    scene = pf.Scene.from_dict(scene_dict(changes))
    wide = estimate_size(scene)["offsets"] >= 100
    saved = os.environ.get("PDFRAC_MEMORY_BYTES")
    if wide:  # keep the build from compiling for minutes: a refusal stops it after the warning
        os.environ["PDFRAC_MEMORY_BYTES"] = "1"
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                scene.build()
            except pf.SceneError:
                if not wide:
                    raise
    finally:
        os.environ.pop("PDFRAC_MEMORY_BYTES", None)
        if saved is not None:
            os.environ["PDFRAC_MEMORY_BYTES"] = saved
    return "warning: " + "; ".join(str(w.message) for w in caught)


def run_message(changes: dict) -> str:
    import pdfrac_jax as pf

    try:
        pf.solve(pf.Scene.from_dict(scene_dict(changes)).build())
    except pf.SimulationError as exc:
        return str(exc)
    return "(ran to the end)"


def markdown_table() -> str:
    import tempfile

    rows = ["| input | message |", "|---|---|"]
    for label, changes, _ in SCENE_CASES:
        rows.append(f"| {label} | {scene_message(changes)} |")
    for label, changes, _ in WARNING_CASES:
        rows.append(f"| {label} | {warning_message(changes)} |")
    for label, changes, _ in RUN_CASES:
        rows.append(f"| {label} | {run_message(changes)} |")
    with tempfile.TemporaryDirectory() as tmp:
        places = prepare(pathlib.Path(tmp))
        for label, argv, _ in CLI_CASES:
            _, err = run_cli(argv, places)
            line = err.strip().splitlines()[-1] if err.strip() else "(nothing)"
            rows.append(f"| {label} | {line.replace(tmp, '/tmp/x')} |")
    return "\n".join(r.replace("\n", " ") for r in rows)


if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(__file__))
    print(markdown_table())
