"""Nothing lost: frames durable as written, runs killed or interrupted at random moments
resume bit for bit, the outcome recorded, the XDMF sidecar opens in ParaView."""

import os
import random
import shutil
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
from helpers import assert_same_datasets, h5_datasets, pdfrac_command, sigint_at_frame, wait_for

import pdfrac_jax as pf
from pdfrac_jax.scene import builtin_scene_text

# 6300 steps of the small plate (2-3 s of stepping, compiled programs cached): long
# enough to be killed mid-run.
LONG = builtin_scene_text("small").replace("end = 100e-6", "end = 3000e-6")


@pytest.fixture(scope="module")
def long_run(tmp_path_factory):
    """The uninterrupted reference, run the way the CLI runs (float32, no x64)."""
    tmp = tmp_path_factory.mktemp("runfile")
    scene = tmp / "long.toml"
    scene.write_text(LONG)
    cache = str(tmp / "xla")
    ref = tmp / "reference.h5"
    subprocess.run(pdfrac_command("run", str(scene), "-o", str(ref), cache=cache), check=True)
    return dict(tmp=tmp, scene=scene, cache=cache, reference=ref)


def _kill_when_grown(proc, path, size: int) -> bool:
    """SIGKILL `proc` once the file at `path` holds `size` bytes: a moment in the run's
    progress whatever the machine's speed (a resumed run's imports and cached compile
    took 2.5 s here and over 8 s on a loaded 2-core host, longer than its stepping).
    False if the process ended first."""
    while proc.poll() is None:
        if os.path.getsize(path) >= size:
            proc.send_signal(signal.SIGKILL)
            return True
        time.sleep(0.002)
    return False


def test_kill_at_random_moments_then_resume_is_bit_identical(long_run, tmp_path):
    rng = random.Random(int(os.environ.get("PDFRAC_KILL_SEED", "14")))
    kills = int(os.environ.get("PDFRAC_KILLS", "3"))
    out = tmp_path / "killed.h5"
    ref = h5_datasets(long_run["reference"])
    full_size = os.path.getsize(long_run["reference"])
    cache = long_run["cache"]
    args = ["run", str(long_run["scene"]), "-o", str(out), "--restart-every", "0"]
    moments, frames_left = [], []
    total = len(ref["time"])
    for _ in range(kills + 4):
        landed = any(0 < n < total for n in frames_left)
        if len(frames_left) >= kills and landed:
            break
        if not out.exists():
            # A kill while the run starts (imports, compile): 0-0.8 s after its file appears.
            command = pdfrac_command(*args, "--overwrite", cache=cache)
            proc = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
            wait_for(out)
            delay = rng.uniform(0.0, 0.8)
            moments.append(f"{delay:.3f} s")
            time.sleep(delay)
            proc.send_signal(signal.SIGKILL)
        else:
            # A kill mid-run: once the file has grown by 5-70% of what the rest of the run
            # writes (frames are written as they are made).
            command = pdfrac_command(
                "run", "--resume", str(out), "--restart-every", "0", cache=cache
            )
            before = os.path.getsize(out)
            fraction = rng.uniform(0.05, 0.7)
            proc = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
            target = before + int(fraction * max(full_size - before, 0))
            moments.append(f"{fraction:.2f} grown")
            _kill_when_grown(proc, out, target)
        _, err = proc.communicate(timeout=300)
        if proc.returncode == 0:  # the run ended before the kill
            break
        assert proc.returncode == -signal.SIGKILL, err
        # What a kill leaves is readable, marked incomplete, and every frame in it equals
        # the uninterrupted run's (durable as written).
        run = pf.read_run(str(out))
        n = len(run.times)
        frames_left.append(n)
        assert ref["time"][:n].tobytes() == run.times.tobytes()
        n_damage = len(run.fields["damage"])
        with h5py.File(out, "r") as f:
            values = f["fields/damage/values"][:n_damage]
        assert values.tobytes() == ref["fields/damage/values"][:n_damage].tobytes()
        if run.completed:  # the kill came after the run had closed its file
            assert n == total
            break
    print(f"kill moments: {moments}; frames in the file after each kill: {frames_left}")
    assert any(0 < n < total for n in frames_left)  # a kill landed mid-run
    with h5py.File(out, "r") as f:
        finished = bool(f.attrs["completed"])
    if not finished:
        subprocess.run(
            pdfrac_command("run", "--resume", str(out), cache=cache),
            check=True,
            capture_output=True,
        )
    assert_same_datasets(long_run["reference"], out)
    with h5py.File(out, "r") as f:
        assert bool(f.attrs["completed"]) and f.attrs["status"] == "completed"
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".partial")]


@pytest.mark.parametrize(
    "signum, code",
    [
        (signal.SIGINT, 130),
        # verification tier (21 s of the default run): SIGTERM takes the same path
        pytest.param(signal.SIGTERM, 143, marks=pytest.mark.slow),
    ],
)
def test_signal_stops_at_a_chunk_with_one_line_then_resume_matches(
    long_run, tmp_path, signum, code
):
    out = tmp_path / "stopped.h5"
    cache = long_run["cache"]
    args = pdfrac_command("run", str(long_run["scene"]), "-o", str(out), cache=cache)
    proc = subprocess.Popen(args, stderr=subprocess.PIPE, text=True)
    wait_for(out)
    time.sleep(1.0)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    if proc.returncode == 0:
        pytest.skip("the run finished before the signal arrived (a very fast machine)")
    lines = [line for line in err.splitlines() if line.strip()]
    name = signal.Signals(signum).name
    assert proc.returncode == code and "Traceback" not in err, err
    assert lines[-1].startswith(f"pdfrac: interrupted by {name} at step ")
    assert lines[-1].endswith(f"continue with: pdfrac run --resume {out}")
    run = pf.read_run(str(out))
    assert not run.completed and run.status.startswith(f"interrupted by {name}")
    subprocess.run(pdfrac_command("run", "--resume", str(out), cache=cache), check=True)
    assert_same_datasets(long_run["reference"], out)


def test_resume_from_python_continues_the_same_setup(tmp_path):
    scene = pf.Scene.from_toml(builtin_scene_text("small"))
    setup = scene.build()
    whole = tmp_path / "whole.h5"
    pf.solve(setup, output=str(whole))
    part = tmp_path / "part.h5"
    with pytest.raises(pf.RunInterrupted) as err:
        pf.solve(setup, output=str(part), on_frame=sigint_at_frame(4), restart_every=None)
    assert err.value.signal_name == "SIGINT" and 0 < err.value.step < setup.n_steps
    with pytest.raises(pf.RunFileError, match="exists; pass --overwrite"):
        pf.solve(setup, output=str(part))
    sol = pf.solve(setup, output=str(part), resume=True)
    assert int(sol.state.step) == setup.n_steps
    assert_same_datasets(whole, part)
    other = pf.Scene.from_dict(
        {**scene.to_dict(), "grid": {"spacing": 0.004, "horizon": 0.012}}
    ).build()
    shutil.copy(part, tmp_path / "again.h5")
    with h5py.File(tmp_path / "again.h5", "r+") as f:
        f.attrs["completed"] = False
    with pytest.raises(pf.RunFileError, match="resume with the scene it was run with"):
        pf.solve(other, output=str(tmp_path / "again.h5"), resume=True)


def test_a_grown_row_that_was_never_written_is_not_read_as_a_frame(tmp_path):
    # What a kill between a dataset's grown extent reaching the disk and its new row's
    # flush leaves (seen in CI): every series one row longer, the new rows fill values.
    setup = pf.Scene.from_toml(builtin_scene_text("small")).build()
    path = tmp_path / "run.h5"
    pf.solve(setup, n_steps=40, output=str(path))
    whole = pf.read_run(str(path))
    with h5py.File(path, "r+") as f:
        assert list(f.attrs["rows_written"]) == [len(whole.times)] * len(f.attrs["rows_written"])
        f.attrs["completed"] = False
        for name in ["time", *(f"energies/{k}" for k in f["energies"])]:
            f[name].resize(f[name].shape[0] + 1, axis=0)
        for group in f["fields"].values():
            for name in ("values", "time"):
                group[name].resize(group[name].shape[0] + 1, axis=0)
    run = pf.read_run(str(path))
    assert run.times.tobytes() == whole.times.tobytes()
    for name, values in whole.fields.items():
        assert run.fields[name].tobytes() == values.tobytes()
        assert run.field_times[name].tobytes() == whole.field_times[name].tobytes()
    for key, series in whole.energies.items():
        assert run.energies[key].tobytes() == series.tobytes()


def test_run_file_locked_by_another_writer_is_not_replaced(tmp_path):
    path = tmp_path / "busy.h5"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import h5py, sys, time; f = h5py.File(sys.argv[1], 'w'); f.flush(); "
            "print('open', flush=True); time.sleep(60)",
            str(path),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "open"
        setup = pf.Scene.from_toml(builtin_scene_text("small")).build()
        with pytest.raises(pf.RunFileError, match="open in another program"):
            pf.solve(setup, n_steps=5, output=str(path), overwrite=True)
    finally:
        holder.kill()
        holder.wait()


PVBATCH = shutil.which("pvbatch")


@pytest.mark.skipif(PVBATCH is None, reason="ParaView (pvbatch) is not installed")
@pytest.mark.parametrize("reader", ["XDMFReader", "Xdmf3ReaderS"])
def test_paraview_reads_the_sidecar_in_the_xy_plane_and_renders(tmp_path, reader):
    out = tmp_path / "run.h5"
    pf.run_scene(pf.load_scene("small"), str(out))
    script = tmp_path / "render.py"
    png = tmp_path / f"{reader}.png"
    names = "FileNames" if reader == "XDMFReader" else "FileName"
    sidecar = str(tmp_path / "run.xdmf")
    script.write_text(
        f"""
from paraview.simple import *
r = {reader}({names}=[{sidecar!r}])
r.UpdatePipelineInformation()
times = r.TimestepValues
r.UpdatePipeline(times[-1])
info = r.GetDataInformation()
print("BOUNDS", *info.GetBounds())
print("RANGE", *r.PointData["damage"].GetRange())
view = CreateRenderView(ViewSize=[400, 240])
view.ViewTime = times[-1]
display = Show(r, view)
ColorBy(display, ("POINTS", "damage"))
ResetCamera(view)
SaveScreenshot({str(png)!r}, view)
"""
    )
    command = [PVBATCH, str(script)]
    if shutil.which("xvfb-run") and not os.environ.get("DISPLAY"):
        command = ["xvfb-run", "-a", *command]
    for _ in range(3):  # xvfb-run's server is sometimes not up yet under load: retry that
        done = subprocess.run(command, capture_output=True, text=True, timeout=300)
        text = done.stdout + done.stderr
        if "bad X server connection" not in text:
            break
    assert done.returncode == 0, text
    assert "HDF5-DIAG" not in text and "Error" not in text, text
    bounds = [
        float(v) for v in next(x for x in text.splitlines() if x.startswith("BOUNDS")).split()[1:]
    ]
    assert bounds[4] == bounds[5] == 0.0  # flat in z: the plate lies in the x-y plane
    assert bounds[0] < 0.01 and bounds[1] > 0.19 and bounds[3] > 0.09
    low, high = (
        float(v) for v in next(x for x in text.splitlines() if x.startswith("RANGE")).split()[1:]
    )
    run = pf.read_run(str(out))
    assert low == 0.0 and high == pytest.approx(float(run.fields["damage"][-1].max()), rel=1e-6)
    from matplotlib.image import imread

    image = imread(png)
    assert image.shape[:2] == (240, 400) and np.ptp(image[..., :3]) > 0.2  # not blank


@pytest.mark.skipif(PVBATCH is None, reason="ParaView (pvbatch) is not installed")
@pytest.mark.parametrize("reader", ["XDMFReader", "Xdmf3ReaderS"])
def test_paraview_reads_a_3d_sidecar_with_its_axes_right(tmp_path, reader):
    scene = pf.load_scene("notched_block").to_dict()
    scene["grid"]["horizon"] = 2 * scene["grid"]["spacing"]  # m = 2: quick to compile
    scene["time"]["end"] = 30e-6
    scene["output"]["every"] = 10e-6
    out = tmp_path / "block.h5"
    pf.run_scene(pf.Scene.from_dict(scene), str(out))
    names = "FileNames" if reader == "XDMFReader" else "FileName"
    script = tmp_path / "read.py"
    script.write_text(
        f"""
from paraview.simple import *
r = {reader}({names}=[{str(tmp_path / "block.xdmf")!r}])
r.UpdatePipelineInformation()
times = r.TimestepValues
r.UpdatePipeline(times[-1])
info = r.GetDataInformation()
print("BOUNDS", *info.GetBounds())
print("POINTS", info.GetNumberOfPoints())
print("RANGE", *r.PointData["u"].GetRange(1))
"""
    )
    command = [PVBATCH, str(script)]
    if shutil.which("xvfb-run") and not os.environ.get("DISPLAY"):
        command = ["xvfb-run", "-a", *command]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    text = done.stdout + done.stderr
    assert done.returncode == 0, text
    assert "HDF5-DIAG" not in text and "Error" not in text, text

    def line(key):
        return [
            float(v) for v in next(x for x in text.splitlines() if x.startswith(key)).split()[1:]
        ]

    # x, y and z where the run file puts them: nodes at h/2 .. L - h/2 on each axis.
    np.testing.assert_allclose(line("BOUNDS"), [0.001, 0.199, 0.001, 0.099, 0.001, 0.019])
    assert line("POINTS") == [100 * 50 * 10]
    u_y = pf.read_run(str(out)).fields["u"][-1, 1]
    np.testing.assert_allclose(line("RANGE"), [u_y.min(), u_y.max()], rtol=1e-6)


def test_half_made_files_of_killed_runs_are_cleaned_up(tmp_path):
    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    )
    stale = tmp_path / f".run.h5.{int(dead.stdout)}.partial"
    stale.write_bytes(b"half a file")
    live = tmp_path / f".run.h5.{os.getppid()}.partial"  # a live process's file stays
    live.write_bytes(b"in progress")
    setup = pf.Scene.from_toml(builtin_scene_text("small")).build()
    pf.solve(setup, n_steps=5, output=str(tmp_path / "run.h5"))
    assert not stale.exists() and live.exists()
