"""Header schemas: a parsed JSON value checked against a declared layout before it is used.

Every file format of the kit carries a JSON header (a memory bank's classes and settings, a
model's config, a result record's values). A reader checks it with :func:`check` against a
small tree of specs before it builds, allocates or indexes anything from it:

    spec = Obj({"format": Str(choices=[FORMAT]), "layers": Int(1, 64),
                "rate": Num(0.0, 1.0), "name": Str(), "notes": Opt(Str())})
    check(header, spec, where=str(path), error=MyFormatError)

Types are exact (``True`` is not an int, ``1`` is a number where a float is wanted), numbers
finite, strings and lists bounded, objects closed: a missing key and an unknown key are both
refused. The first mismatch raises ``error`` (a ``ValueError`` subclass) naming ``where``,
the key's path (``config.layers``, ``runs.short[3].total``), what was expected and what was
received. :func:`dataclass_spec` derives an object spec from a config dataclass's fields, so
a new field cannot be forgotten; the sizes that allocate or build get explicit bounds.
"""

from __future__ import annotations

import dataclasses
import json
import math
import types
import typing
from collections.abc import Mapping

__all__ = ["Bool", "Dict", "Int", "Json", "List", "Num", "Obj", "Opt", "Spec", "Str", "check",
           "dataclass_spec", "parse_json", "MAX_DEPTH"]  # fmt: skip

MAX_DEPTH = 32  # nesting of any JSON value the kit reads (its own headers nest 4 deep)
MAX_INT = 2**53  # beyond this a JSON number no longer round-trips through a float
MAX_STR = 10_000
MAX_LIST = 1_000_000


class Spec:
    """One node of a schema."""

    def describe(self) -> str:
        raise NotImplementedError

    def first_error(self, value, path: str):
        """``(path, expected, got)`` of the first mismatch, or ``None``."""
        raise NotImplementedError

    def __repr__(self) -> str:
        return self.describe()


def _got(value) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


@dataclasses.dataclass(frozen=True, repr=False)
class Int(Spec):
    """An integer (never a bool or a float) in ``[lo, hi]``."""

    lo: int = 0
    hi: int = MAX_INT

    def describe(self):
        return f"an integer in [{self.lo}, {self.hi}]"

    def first_error(self, value, path):
        ok = type(value) is int and self.lo <= value <= self.hi
        return None if ok else (path, self.describe(), _got(value))


@dataclasses.dataclass(frozen=True, repr=False)
class Num(Spec):
    """A finite number (an int or a float, never a bool) in ``[lo, hi]``."""

    lo: float = -math.inf
    hi: float = math.inf

    def describe(self):
        return f"a finite number in [{self.lo:g}, {self.hi:g}]"

    def first_error(self, value, path):
        ok = type(value) in (int, float) and math.isfinite(value) and self.lo <= value <= self.hi
        return None if ok else (path, self.describe(), _got(value))


@dataclasses.dataclass(frozen=True, repr=False)
class Bool(Spec):
    """``true`` or ``false``."""

    def describe(self):
        return "true or false"

    def first_error(self, value, path):
        return None if type(value) is bool else (path, self.describe(), _got(value))


@dataclasses.dataclass(frozen=True, repr=False)
class Str(Spec):
    """A string of at most ``max_len`` characters, one of ``choices`` when given."""

    max_len: int = MAX_STR
    choices: tuple | None = None

    def describe(self):
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        return f"a string of at most {self.max_len} characters"

    def first_error(self, value, path):
        ok = type(value) is str and len(value) <= self.max_len and (
            self.choices is None or value in self.choices)  # fmt: skip
        return None if ok else (path, self.describe(), _got(value))


@dataclasses.dataclass(frozen=True, repr=False)
class Opt(Spec):
    """``null`` or a value of ``spec``."""

    spec: Spec

    def describe(self):
        return f"null or {self.spec.describe()}"

    def first_error(self, value, path):
        return None if value is None else self.spec.first_error(value, path)


@dataclasses.dataclass(frozen=True, repr=False)
class List(Spec):
    """A list of ``min_len`` to ``max_len`` values of ``item``."""

    item: Spec
    max_len: int = MAX_LIST
    min_len: int = 0

    def describe(self):
        return f"a list of {self.min_len} to {self.max_len} items"

    def first_error(self, value, path):
        if type(value) is not list or not self.min_len <= len(value) <= self.max_len:
            got = f"a list of {len(value)}" if type(value) is list else _got(value)
            return path, self.describe(), got
        for i, x in enumerate(value):
            err = self.item.first_error(x, f"{path}[{i}]")
            if err:
                return err
        return None


@dataclasses.dataclass(frozen=True, repr=False)
class Obj(Spec):
    """An object with exactly the keys of ``fields`` (each checked by its spec), plus any
    of ``optional``; ``extra=True`` admits unknown keys (a free-form ``info``)."""

    fields: Mapping
    optional: Mapping = dataclasses.field(default_factory=dict)
    extra: bool = False

    def describe(self):
        return "an object with keys " + ", ".join(sorted(self.fields))

    def first_error(self, value, path):
        if not isinstance(value, dict):
            return path, self.describe(), _got(value)
        missing = sorted(k for k in self.fields if k not in value)
        if missing:
            key = missing[0]
            return _join(path, key), self.fields[key].describe(), "nothing (the key is missing)"
        if not self.extra:
            unknown = sorted(k for k in value if k not in self.fields and k not in self.optional)
            if unknown:
                known = ", ".join(sorted([*self.fields, *self.optional]))
                return _join(path, str(unknown[0])), f"only the keys {known}", "an unknown key"
        for specs in (self.fields, self.optional):  # a spec nests a few deep: recursion is bounded
            for k, spec in specs.items():
                if k in value:
                    err = spec.first_error(value[k], _join(path, k))
                    if err:
                        return err
        return None


@dataclasses.dataclass(frozen=True, repr=False)
class Dict(Spec):
    """An object with any string keys (at most ``max_len``), each value of ``value``."""

    value: Spec
    max_len: int = 10_000

    def describe(self):
        return f"an object of at most {self.max_len} keys"

    def first_error(self, value, path):
        if not isinstance(value, dict) or len(value) > self.max_len:
            return path, self.describe(), _got(value)
        for k, v in value.items():
            err = self.value.first_error(v, _join(path, k))
            if err:
                return err
        return None


@dataclasses.dataclass(frozen=True, repr=False)
class Json(Spec):
    """Any JSON value: finite numbers, bounded strings and lists, nested at most ``depth``."""

    depth: int = MAX_DEPTH

    def describe(self):
        return f"a JSON value nested at most {self.depth} deep, with finite numbers"

    def first_error(self, value, path):
        stack = [(value, path, 0)]
        while stack:  # iterative: a deep value must not exhaust the interpreter's stack
            v, p, d = stack.pop()
            if d > self.depth:
                return p, self.describe(), "a deeper value"
            if isinstance(v, dict):
                stack.extend((x, _join(p, k), d + 1) for k, x in v.items())
            elif type(v) is list:
                stack.extend((x, f"{p}[{i}]", d + 1) for i, x in enumerate(v))
            elif type(v) is float and not math.isfinite(v):
                return p, "a finite number", _got(v)
            elif type(v) is str and len(v) > MAX_STR:
                return p, f"a string of at most {MAX_STR} characters", f"{len(v)} characters"
            elif not (v is None or type(v) in (bool, int, float, str)):
                return p, "a JSON value", type(v).__name__
        return None


def _short(path: str) -> str:
    return path if len(path) <= 120 else path[:60] + "..." + path[-57:]


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else str(key)


def check(value, spec: Spec, *, where: str, error: type[ValueError] = ValueError, path: str = ""):
    """Raise ``error("{where}: {path}: expected ..., got ...")`` at the first part of
    ``value`` that ``spec`` does not admit; return ``value`` when all of it fits."""
    err = spec.first_error(value, path)
    if err is not None:
        at, expected, got = err
        raise error(f"{where}: {_short(at) or 'header'}: expected {expected}, got {got}")
    return value


def dataclass_spec(cls, bounds: Mapping | None = None) -> Obj:
    """The object spec of a config dataclass's ``to_json``/``asdict`` form: one key per
    field, each typed from its annotation (int, float, bool, str, ``X | None``, tuples as
    lists, nested dataclasses recursively). ``bounds`` gives the spec of any field by name
    (``{"layers": Int(1, 64)}``): every size that allocates or builds needs one, since an
    unbounded ``Int()`` admits up to 2**53."""
    bounds = dict(bounds or {})
    hints = typing.get_type_hints(cls)
    fields = {}
    for f in dataclasses.fields(cls):
        fields[f.name] = bounds.pop(f.name) if f.name in bounds else _spec_of(hints[f.name])
    if bounds:
        raise ValueError(f"bounds: {sorted(bounds)} are not fields of {cls.__name__}")
    return Obj(fields)


def _spec_of(hint) -> Spec:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        rest = [a for a in args if a is not type(None)]
        inner = _spec_of(rest[0]) if len(rest) == 1 else Json()
        return Opt(inner) if type(None) in args else inner
    if origin in (tuple, list):
        return List(_spec_of(args[0]) if args else Json(), max_len=10_000)
    if origin is typing.Literal:
        return Str(choices=tuple(args))
    if dataclasses.is_dataclass(hint):
        return dataclass_spec(hint)
    simple = {bool: Bool(), int: Int(), float: Num(), str: Str()}
    if hint in simple:
        return simple[hint]
    return Json()


MAX_NUMBER_CHARS = 40  # digits of one JSON number: a float64 needs 17, an int64 19


def parse_json(data: bytes | str, *, where: str, error: type[ValueError] = ValueError,
               depth: int = MAX_DEPTH):  # fmt: skip
    """The JSON value in ``data`` (UTF-8 bytes or text), parsed strictly: valid UTF-8, no
    NaN or Infinity, no number longer than 40 characters, nesting at most ``depth`` deep.
    Anything else raises ``error`` naming ``where``."""
    if isinstance(data, bytes | bytearray | memoryview):
        try:
            data = bytes(data).decode("utf-8")
        except UnicodeDecodeError as err:
            raise error(f"{where}: expected UTF-8 text, got byte {err.object[err.start]:#04x} "
                        f"at offset {err.start}") from None  # fmt: skip

    def number(kind):
        def parse(text):
            if len(text) > MAX_NUMBER_CHARS:
                raise error(f"{where}: expected numbers of at most {MAX_NUMBER_CHARS} "
                            f"characters, got one of {len(text)}")  # fmt: skip
            return kind(text)
        return parse

    def constant(name):
        raise error(f"{where}: expected finite numbers, got {name}")

    try:
        value = json.loads(data, parse_int=number(int), parse_float=number(float),
                           parse_constant=constant)  # fmt: skip
    except RecursionError:
        raise error(f"{where}: expected JSON nested at most {depth} deep, got deeper") from None
    except json.JSONDecodeError as err:
        raise error(f"{where}: not JSON ({err})") from None
    bad = Json(depth).first_error(value, "")
    if bad is not None:
        at, expected, got = bad
        raise error(f"{where}: {_short(at) or 'document'}: expected {expected}, got {got}")
    return value
