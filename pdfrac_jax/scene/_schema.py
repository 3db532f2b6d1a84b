"""The strict scene schema: each spec's field annotations are its types, checked on
construction and when read from TOML, with the key, the value and what is expected.

Accepted: an integer where a number is expected (TOML writes 1 for 1.0); a TOML list
for a tuple; a single table where a list of tables is expected. Refused: a boolean for
a number, a number for a boolean, a string for anything else, a list of the wrong
length, unknown keys (with a "did you mean" suggestion).
"""

import dataclasses
import difflib
import json
import re
import types
import typing
from typing import Any, ClassVar

import equinox as eqx

from .._errors import SceneError


def _toml(value) -> str:
    """A value as a user wrote it in TOML (true, "text", [1, 2])."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # escapes newlines and quotes
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml(v)}" for k, v in value.items()) + "}"
    return repr(value)


def _toml_key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else _toml(key)


def _expected(annotation) -> str:
    """What an annotation asks for, in words."""
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if annotation is float:
        return "a number"
    if annotation is int:
        return "an integer"
    if annotation is bool:
        return "true or false"
    if annotation is str:
        return "a string"
    if isinstance(annotation, type) and issubclass(annotation, Spec):
        return "a table"
    if origin in (types.UnionType, typing.Union):
        return " or ".join(_expected(a) for a in args if a is not type(None))
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_plural(args[0])}"
        return f"a list of {len(args)} {_plural(args[0])}"
    return str(annotation)


def _plural(annotation) -> str:
    words = {float: "numbers", int: "integers", bool: "booleans", str: "strings"}
    if annotation in words:
        return words[annotation]
    if isinstance(annotation, type) and issubclass(annotation, Spec):
        return "tables"
    return _expected(annotation).replace("a list of", "lists of")


def convert(path: str, annotation, value):
    """`value` checked against `annotation` and brought to the spec's form (tuples,
    floats, nested specs); SceneError naming `path` otherwise."""
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)

    def refuse():
        raise SceneError(
            f"{path} = {_toml(value)} is not {_expected(annotation)}; give {_expected(annotation)}."
        )

    if origin in (types.UnionType, typing.Union):
        if value is None and type(None) in args:
            return None
        options = [a for a in args if a is not type(None)]
        if len(options) == 1:  # `X | None`: X's own message (a table's key, its rule)
            return convert(path, options[0], value)
        for option in options[:-1]:
            try:
                return convert(path, option, value)
            except SceneError:
                pass
        try:
            return convert(path, options[-1], value)
        except SceneError:
            refuse()
    if annotation is Any:
        return value
    if annotation is bool:
        if not isinstance(value, bool):
            refuse()
        return value
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            refuse()
        return value
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            refuse()
        return float(value)
    if annotation is str:
        if not isinstance(value, str):
            refuse()
        return value
    if isinstance(annotation, type) and issubclass(annotation, Spec):
        if isinstance(value, annotation):
            return value
        if not isinstance(value, dict):
            refuse()
        return annotation.from_dict(value, path)
    if origin is tuple:
        item_is_spec = isinstance(args[0], type) and issubclass(args[0], Spec)
        if item_is_spec and isinstance(value, dict):
            value = [value]  # one [[table]] written as [table]
        if not isinstance(value, list | tuple):
            refuse()
        if len(args) == 2 and args[1] is Ellipsis:
            items = args[0:1] * len(value)
        else:
            items = args
            if len(value) != len(args):
                refuse()
        return tuple(
            convert(f"{path}[{i}]", item, v)
            for i, (item, v) in enumerate(zip(items, value, strict=True))
        )
    raise TypeError(f"no schema rule for {annotation!r} at {path}")  # a bug in a spec


def _did_you_mean(value, names) -> str:
    close = difflib.get_close_matches(str(value), list(names), n=1)
    return f" Did you mean {close[0]!r}?" if close else ""


def _suggest(key: str, names) -> str:
    return _did_you_mean(key, names) or f" Known keys: {', '.join(names)}."


def check_choice(path: str, value, choices) -> None:
    """`value` is one of `choices`; else SceneError with the closest name."""
    if value not in choices:
        hint = _did_you_mean(value, choices)
        raise SceneError(f"{path} = {value!r} is not one of {tuple(choices)}.{hint}")


class Spec(eqx.Module):
    """A typed, validated section of a scene (frozen). `section` names it in messages.

    Subclasses declare typed fields and put their value rules in `validate`; the types
    are checked first, so `validate` sees values of the declared types only.
    """

    section: ClassVar[str] = "scene"
    what: ClassVar[str] = "the scene"  # the top level, in messages
    quiet_defaults: ClassVar[tuple[str, ...]] = ()

    def __check_init__(self):
        hints = typing.get_type_hints(type(self))
        for f in dataclasses.fields(self):
            if f.name in hints:
                convert(self._key(f.name), hints[f.name], getattr(self, f.name))
        self.validate()

    def validate(self) -> None:
        """Value rules (ranges, choices, consistency); raise SceneError."""

    def _key(self, name: str) -> str:
        return f"{self.section}.{name}" if self.section != "scene" else name

    @classmethod
    def from_dict(cls, data: dict, path: str | None = None):
        """The spec from a TOML table, every key and type checked."""
        path = cls.section if path is None else path
        where = path if path != "scene" else cls.what
        prefix = "" if path == "scene" else path + "."
        if not isinstance(data, dict):
            raise SceneError(f"{where} = {_toml(data)} must be a table.")
        hints = typing.get_type_hints(cls)
        fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
        kwargs = {}
        for key, value in data.items():
            if key not in fields:
                raise SceneError(f"unknown key {prefix}{key!r}.{_suggest(key, list(fields))}")
            kwargs[key] = convert(prefix + key, hints[key], value)
        missing = [
            name
            for name, f in fields.items()
            if name not in kwargs
            and f.default is dataclasses.MISSING
            and f.default_factory is dataclasses.MISSING
        ]
        if missing:
            raise SceneError(f"{where} is missing required key(s): {', '.join(missing)}.")
        try:
            return cls(**kwargs)
        except SceneError as exc:
            message = str(exc)
            own = cls.section + "."
            if path != cls.section and message.startswith(own):
                message = prefix + message[len(own) :]  # load.force -> load[1].force
            raise SceneError(message) from None

    def to_dict(self) -> dict:
        """The spec as a TOML table (None and empty lists left out, and the keys of
        `quiet_defaults` at their defaults: keys added later, so that the scene text of a
        run that does not use them stays as it was)."""
        out = {}
        for f in dataclasses.fields(self):
            value = _plain(getattr(self, f.name))
            if value is None or value == {} or (value == [] and _is_spec_list(self, f.name)):
                continue
            if f.name in self.quiet_defaults and value == f.default:
                continue
            out[f.name] = value
        return out


def _is_spec_list(spec, name) -> bool:
    args = typing.get_args(typing.get_type_hints(type(spec))[name])
    return bool(args) and isinstance(args[0], type) and issubclass(args[0], Spec)


def _plain(value):
    if isinstance(value, Spec):
        return value.to_dict()
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value
