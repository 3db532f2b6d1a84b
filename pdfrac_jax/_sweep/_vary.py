"""What a sweep varies: scene keys (dotted paths, lists indexed by number), their values
(`--vary KEY=VALUES`), their units, and the members as a grid or zipped lists."""

import itertools
from collections.abc import Sequence

import numpy as np

from .._errors import SceneError

# Units of the scene keys a sweep is likely to vary (by the key's last name), stored as
# the `units` attribute of each member parameter; "" where the key is dimensionless.
KEY_UNITS = {
    "spacing": "m",
    "horizon": "m",
    "fracture_energy": "J/m^2",
    "density": "kg/m^3",
    "youngs_modulus": "Pa",
    "shear_modulus": "Pa",
    "strength": "Pa",
    "bond_energy": "J/m^2",
    "bond_stiffness": "J/m^3",
    "force": "N/m^3",
    "duration": "s",
    "start": "s",
    "stop": "s",
    "end": "s",
    "dt": "s",
    "velocity": "m/s",
    "lower": "m",
    "upper": "m",
    "center": "m",
    "radius": "m",
    "traction": "N/m^2",
    "release": "s",
    "reference": "m",
}


def key_units(key: str) -> str:
    """The SI unit of a scene key such as load.0.force.1 ("" if dimensionless or unknown)."""
    names = [p for p in key.split(".") if not p.lstrip("-").isdigit()]
    return KEY_UNITS.get(names[-1], "") if names else ""


def parse_values(text: str) -> list:
    """VALUES of --vary KEY=VALUES: 'a,b,c' (numbers or words) or 'start:stop:count'
    (count values evenly spaced, both ends included)."""
    text = text.strip()
    if text.count(":") == 2 and "," not in text:
        start, stop, count = text.split(":")
        try:
            n = int(count)
            lo, hi = float(start), float(stop)
        except ValueError:
            raise SceneError(
                f"--vary values {text!r}: a range is start:stop:count, e.g. 0.2e9:0.3e9:5."
            ) from None
        if n < 1:
            raise SceneError(f"--vary values {text!r}: count = {n} must be >= 1.")
        return [float(v) for v in np.linspace(lo, hi, n)]
    values = []
    for item in text.split(","):
        item = item.strip()
        if not item:
            raise SceneError(f"--vary values {text!r} has an empty entry; e.g. 1.0,2.0,3.0.")
        try:
            number = float(item)
            values.append(int(item) if item.lstrip("+-").isdigit() else number)
        except ValueError:
            values.append(item)
    return values


def parse_vary(option: str) -> tuple[str, list]:
    """KEY=VALUES of `pdfrac sweep --vary` as (key, values)."""
    key, sep, values = option.partition("=")
    if not sep or not key.strip():
        raise SceneError(
            f"--vary {option!r}: write KEY=VALUES, e.g. --vary material.fracture_energy=100,135."
        )
    return key.strip(), parse_values(values)


def set_key(data: dict, key: str, value, option: str = "--vary") -> dict:
    """A copy of a scene's TOML table with the dotted key (lists indexed by number) set;
    `option` names where the key came from in messages."""
    from ..scene._schema import _suggest

    data = _copy(data)
    parts = key.split(".")
    node = data
    for depth, part in enumerate(parts):
        where = ".".join(parts[:depth]) or "the scene"
        last = depth == len(parts) - 1
        if isinstance(node, list):
            if not part.lstrip("-").isdigit() or not -len(node) <= int(part) < len(node):
                raise SceneError(
                    f"{option} {key}: {where} is a list of {len(node)}; index it with 0 to "
                    f"{len(node) - 1} (e.g. {where}.0)."
                )
            index = int(part)
            if last:
                node[index] = value
            else:
                node = node[index]
        elif isinstance(node, dict):
            if last:
                node[part] = value  # the scene's own check names an unknown key
            elif part not in node:
                raise SceneError(f"{option} {key}: {where} has no {part!r}.{_suggest(part, node)}")
            else:
                node = node[part]
        else:
            raise SceneError(f"{option} {key}: {where} is a value ({node!r}), not a table or list.")
    return data


def set_keys(data: dict, values: dict, option: str = "--vary") -> dict:
    """A copy of a scene's TOML table with every dotted key of `values` set (`set_key`)."""
    for key, value in values.items():
        data = set_key(data, key, value, option=option)
    return data


def _copy(data):
    if isinstance(data, dict):
        return {k: _copy(v) for k, v in data.items()}
    if isinstance(data, list):
        return [_copy(v) for v in data]
    return data


def member_values(vary: dict[str, Sequence], *, zipped: bool = False) -> list[dict]:
    """The members' parameter values: the grid of all combinations, or (zipped) the
    i-th value of every key for member i."""
    keys = list(vary)
    lists = [list(vary[k]) for k in keys]
    if not keys:
        raise SceneError("a sweep needs at least one --vary KEY=VALUES.")
    for k, v in zip(keys, lists, strict=True):
        if not v:
            raise SceneError(f"--vary {k}: no values given.")
    if zipped:
        lengths = {k: len(v) for k, v in zip(keys, lists, strict=True)}
        if len(set(lengths.values())) > 1:
            raise SceneError(f"--zip needs the same number of values for every key; got {lengths}.")
        rows = zip(*lists, strict=True)
    else:
        rows = itertools.product(*lists)
    return [dict(zip(keys, row, strict=True)) for row in rows]
