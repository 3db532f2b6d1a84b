"""Every key a scene takes, read from the schema itself (the specs' typed fields and
docstrings), so that what the documentation lists cannot drift from what is checked."""

import dataclasses
import inspect
import types
import typing

from ._schema import Spec, _expected, _toml


@dataclasses.dataclass(frozen=True)
class SceneKey:
    """One key of a scene section: its name, the type it expects in words, its TOML
    default ("" where it is required or holds tables), and whether a scene must give it."""

    name: str
    expects: str
    default: str
    required: bool


@dataclasses.dataclass(frozen=True)
class SceneSection:
    """A section of the scene: its TOML header, what it is (the spec's docstring) and
    its keys."""

    header: str
    doc: str
    keys: tuple[SceneKey, ...]


def scene_sections() -> list[SceneSection]:
    """The scene schema, section by section (the top level first), with every key."""
    from ._scene import Scene

    sections: list[SceneSection] = []
    _walk(Scene, "", "", sections)
    return sections


def _spec_of(annotation) -> tuple[type | None, bool]:
    """(the Spec a field holds, whether as an array of tables)."""
    if isinstance(annotation, type) and issubclass(annotation, Spec):
        return annotation, False
    if typing.get_origin(annotation) in (types.UnionType, typing.Union):  # `X | None`
        options = [a for a in typing.get_args(annotation) if a is not type(None)]
        if len(options) == 1:
            return _spec_of(options[0])
    if typing.get_origin(annotation) is tuple:
        args = typing.get_args(annotation)
        if args and isinstance(args[0], type) and issubclass(args[0], Spec):
            return args[0], True
    return None, False


def _walk(spec: type, prefix: str, header: str, sections: list) -> None:
    hints = typing.get_type_hints(spec)
    keys, nested = [], []
    for f in dataclasses.fields(spec):
        if not f.init:
            continue
        inner, many = _spec_of(hints[f.name])
        required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        if inner is not None and inner.__name__ != "ShapeSpec":
            name = f"{prefix}{f.name}"
            nested.append((inner, name, f"[[{name}]]" if many else f"[{name}]"))
            continue
        default = ""
        if not required and inner is None:
            default = _toml(f.default) if f.default is not None else "(none)"
        if inner is None:
            expects = _expected(hints[f.name])
        else:
            expects = "shape tables (as [body])" if many else "a shape table (as [body])"
        keys.append(SceneKey(f.name, expects, default, required))
    doc = inspect.cleandoc(spec.__doc__ or "")
    sections.append(SceneSection(header or "(top level)", doc, tuple(keys)))
    for inner, name, head in nested:
        _walk(inner, name + ".", head, sections)
