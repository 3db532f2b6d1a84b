"""The per-member summary of a sweep: crack read-outs, final energies, the energy
residual and the outcome, as columns (HDF5 /summary and a CSV file)."""

import csv
import math
import warnings

import numpy as np

from .._fields import ENERGY_NAMES, energy_units

COLUMN_UNITS = {
    "member": "",
    "status": "",
    "finite": "",
    "nonfinite_step": "",
    "branching_time": "s",
    "branching_x": "m",
    "branching_y": "m",
    "mean_tip_speed": "m/s",
    "crack_length": "m",
    "crack_area": "m^2",
    "griffith_ratio": "",
    "max_relative_residual": "",
}


def summarize(sweep, status, nonfinite, save_steps, dt, energies, read_field, field_steps):
    """The summary table {column: [n_members]} and the columns' SI units.

    Crack read-outs (branching time and point, mean tip speed, grown length, Griffith
    ratio; in 3D branching time, mean front speed, grown area, Griffith ratio) come
    from the member's damage frames through `analysis.analyse` (`analyse_3d`) when
    damage is saved and the member stayed finite (NaN otherwise); final energies are the last
    frame's; max_relative_residual is max |residual| / (K + E + D + |W_ext|) over the
    frames from step 20 on (where `solve` checks it).
    """
    from .._runfile import RunData
    from ..analysis import analyse, analyse_3d

    n = sweep.n_members
    table: dict = {"member": np.arange(n)}
    units = dict(COLUMN_UNITS)
    for key, values in sweep.parameters.items():
        table[key] = np.asarray(values)
        units[key] = sweep.units.get(key, "")
    table["status"] = np.asarray(status, dtype=object)
    table["finite"] = np.asarray([not s.startswith("non-finite") for s in status])
    table["nonfinite_step"] = nonfinite
    lattice = sweep.template.simulation.lattice
    three_d = lattice.dim == 3
    crack_cols = (
        ("branching_time", "mean_tip_speed", "crack_area", "griffith_ratio")
        if three_d
        else (
            "branching_time",
            "branching_x",
            "branching_y",
            "mean_tip_speed",
            "crack_length",
            "griffith_ratio",
        )
    )
    for col in crack_cols:
        table[col] = np.full(n, np.nan)
    coordinates = lattice.coordinates()
    if "damage" in field_steps:
        damage_times = np.asarray(field_steps["damage"], np.float64) * dt
        for i in range(n):
            scene = sweep.scenes[i]
            if not table["finite"][i] or scene is None:
                continue
            run = RunData(
                x=coordinates[0],
                y=coordinates[1],
                z=coordinates[2] if three_d else None,
                scene_toml=scene.to_toml(),
                times=np.asarray(save_steps, np.float64) * dt,
                energies={k: v[i] for k, v in energies.items()},
                field_times={"damage": damage_times},
                fields={"damage": read_field("damage", i)},
            )
            result = analyse_3d(run) if three_d else analyse(run)
            hist = result["history"]
            if three_d:
                table["branching_time"][i] = _nan(hist.branching_time)
                table["mean_tip_speed"][i] = _nan(result["mean_speed"])
                table["crack_area"][i] = hist.area[-1]
                table["griffith_ratio"][i] = _nan(result["griffith_ratio"])
                continue
            if hist.branching_time is not None:
                table["branching_time"][i] = hist.branching_time
                if hist.branching_point is not None:
                    table["branching_x"][i], table["branching_y"][i] = hist.branching_point
            table["mean_tip_speed"][i] = _nan(result["mean_speed"])
            table["crack_length"][i] = result["final_length"]
            table["griffith_ratio"][i] = _nan(result["griffith_ratio"])
    if energies:
        for key in ENERGY_NAMES:
            table[f"final_{key}"] = np.asarray(energies[key][:, -1], np.float64)
            units[f"final_{key}"] = energy_units(lattice.dim)
        scale = (
            energies["kinetic"]
            + energies["elastic"]
            + energies["damage"]
            + np.abs(energies["external_work"])
        )
        rel = np.abs(energies["residual"]) / np.where(scale > 0, scale, np.nan)
        checked = np.asarray(save_steps) >= 20
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN rows: flagged members
            table["max_relative_residual"] = (
                np.nanmax(np.where(checked, rel, np.nan), axis=1)
                if checked.any()
                else np.full(n, np.nan)
            )
    return table, units


def _nan(value) -> float:
    return float("nan") if value is None else float(value)


def write_csv(path: str, table: dict, units: dict) -> None:
    """The summary as CSV: a header of `column [unit]`, one row per member."""
    names = list(table)
    header = [f"{k} [{units[k]}]" if units.get(k) else k for k in names]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for i in range(len(table["member"])):
            row = []
            for k in names:
                v = table[k][i]
                if isinstance(v, float | np.floating):
                    row.append("" if math.isnan(v) else f"{float(v):.9g}")
                elif isinstance(v, np.bool_ | bool):
                    row.append("true" if v else "false")
                else:
                    row.append(str(v))
            w.writerow(row)
