"""The input contract of every JSON reader: bounded parsing plus one small schema validator.

Every JSON document smartshapes reads (worlds, palettes, element objects, SCENE.json,
FEATURES.json, parts graphs / rules / labels / cuts, the PNG heightmap text chunk, the ``.stf``
header) goes through :func:`parse_json` and, where the format is known, :func:`check`:

1. **Bounded parsing** (:func:`parse_json`): before :mod:`json` builds a single Python object the
   text is scanned (string literals blanked out) for its size, its nesting depth and its number of
   items, so a deeply nested document cannot raise ``RecursionError`` and a small file cannot
   expand into gigabytes of Python objects. ``NaN``/``Infinity`` literals, numbers that overflow
   a float (``1e400``) and integers with more than 40 digits are refused while parsing.
2. **Types and ranges** (:func:`check`): a schema built from the small classes below (:class:`Obj`,
   :class:`Arr`, :class:`Num`, :class:`Str`, ...) checks the types, the lengths and that every
   number is finite and inside the range the format allows.

Why a small validator and not ``jsonschema``: jsonschema's messages quote the offending value
(``'admin,hunter2' is not of type 'number'``), which is exactly what an error message must never
do; its validation is recursive on the document (so it needs the depth bound anyway); it has no
notion of "finite" (JSON has no NaN, but Python callers pass them); and it would be one more
dependency for ~300 lines. Here every message is ``FILE: at $.path: expected WHAT, found KIND`` --
the file, the position and what was expected, never the content: keys the file chose (map keys)
appear in positions by their index (``$.points[key #3]``). Readers convert a validated document
through :func:`guarded`, which also removes from their own semantic messages ("unknown point
'p7'") every string the document holds (:func:`redact`).

Examples
--------
>>> schema = Obj({"x": Num(lo=0), "tags": Arr(Str())}, required=("x",))
>>> check({"x": 1.5, "tags": ["a"]}, schema, where="a.json")
{'x': 1.5, 'tags': ['a']}
>>> check({"x": "abc"}, schema, where="a.json")
Traceback (most recent call last):
...
smartshapes.errors.BadFile: a.json: at $.x: expected a finite number >= 0, found a string
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from smartshapes.errors import BadFile

__all__ = [
    "Limits",
    "DEFAULT_LIMITS",
    "parse_json",
    "check",
    "Schema",
    "Any_",
    "Num",
    "Int",
    "Str",
    "Bool",
    "Null",
    "Arr",
    "Tup",
    "Obj",
    "Map",
    "OneOf",
    "Nullable",
    "COORD",
    "BIG",
    "describe_kind",
    "SCHEMAS",
    "register_schema",
    "schema_for",
    "guarded",
    "redact",
    "doc_strings",
]

#: largest magnitude of a coordinate or length we accept from a file (world units / metres)
COORD = 1e9
#: largest magnitude of any other number we accept (intensities, counts, weights)
BIG = 1e12


# ==========================================================================================
# Bounded parsing
# ==========================================================================================


@dataclass(frozen=True)
class Limits:
    """Bounds :func:`parse_json` enforces before building the document.

    max_bytes : int
        Largest document, in bytes of UTF-8 text.
    max_depth : int
        Deepest nesting of arrays/objects (``[[1]]`` has depth 2).
    max_items : int
        Most items: separators (``,``) plus containers, an upper bound of the number of Python
        objects json builds (each costs 30-100 bytes, so the default bounds a document to a few
        hundred MB in memory).
    """

    max_bytes: int = 256 * 1024 * 1024
    max_depth: int = 64
    max_items: int = 8_000_000

    def with_(self, **kw: int) -> "Limits":
        return Limits(**{**self.__dict__, **kw})


DEFAULT_LIMITS = Limits()

_STRING = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"', re.S)
_LUT = np.zeros(256, dtype=np.int8)
_LUT[[ord("["), ord("{")]] = 1
_LUT[[ord("]"), ord("}")]] = -1
_CHUNK = 8 * 1024 * 1024


class _NumberError(ValueError):
    def __init__(self, literal: str, problem: str):
        super().__init__(problem)
        self.literal = literal
        self.problem = problem


def _parse_float(s: str) -> float:
    v = float(s)
    if not math.isfinite(v):
        raise _NumberError(s, "a number too large for a 64-bit float (beyond 1.8e308)")
    return v


def _parse_int(s: str) -> int:
    if len(s.lstrip("-")) > 40:
        raise _NumberError(s, "an integer with more than 40 digits")
    return int(s)


def _parse_constant(s: str) -> Any:
    raise _NumberError(s, f"{s}, which is not a JSON number (JSON has no NaN or infinities)")


def _line_col(text: str, pos: int) -> tuple[int, int]:
    line = text.count("\n", 0, pos) + 1
    return line, pos - (text.rfind("\n", 0, pos) + 1) + 1


def _max_depth(skeleton: str) -> int:
    """Deepest bracket nesting of ``skeleton`` (text with string literals blanked), chunked."""
    raw = skeleton.encode("utf-8", errors="replace")
    depth, top = 0, 0
    for start in range(0, len(raw), _CHUNK):
        steps = _LUT[np.frombuffer(raw, dtype=np.uint8, count=min(_CHUNK, len(raw) - start), offset=start)]
        steps = steps[steps != 0]
        if steps.size:
            run = np.cumsum(steps, dtype=np.int64) + depth
            top = max(top, int(run.max()))
            depth = int(run[-1])
    return top


def parse_json(data: bytes | str, where: str | os.PathLike[str], *, limits: Limits = DEFAULT_LIMITS, what: str = "JSON") -> Any:
    """Parse JSON text within ``limits``; :class:`BadFile` naming ``where`` for anything wrong.

    Parameters
    ----------
    data : bytes or str
        The document (bytes are decoded as UTF-8, a BOM is allowed).
    where : str or path
        The file (or ``"FILE: header"``) named in errors.
    limits : Limits
    what : str
        What the document is, for messages ("world JSON", ".stf header").

    Returns
    -------
    The parsed document (dict, list, str, int, float, bool or None).
    """
    if isinstance(data, (bytes, bytearray, memoryview)):
        raw = bytes(data)
        if len(raw) > limits.max_bytes:
            raise BadFile(where, f"{what} of {len(raw)} bytes is larger than the {limits.max_bytes} allowed")
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError as e:
            raise BadFile(where, f"is not UTF-8 text (byte offset {e.start})", f"save it as UTF-8 {what}") from None
    else:
        text = data
        if len(text) > limits.max_bytes:
            raise BadFile(where, f"{what} of {len(text)} characters is larger than the {limits.max_bytes} allowed")
    if not text.strip():
        raise BadFile(where, f"is empty: no {what} document", "the file was not written completely; write it again")
    skeleton = _STRING.sub('""', text)
    items = skeleton.count(",") + skeleton.count("[") + skeleton.count("{")
    if items > limits.max_items:
        raise BadFile(where, f"{what} holds about {items} items, more than the {limits.max_items} allowed", "split the data or raise the limit")
    depth = _max_depth(skeleton)
    if depth > limits.max_depth:
        raise BadFile(
            where,
            f"{what} is nested {depth} levels deep, more than the {limits.max_depth} allowed",
            "no smartshapes file nests that deep; is it the right file?",
        )
    try:
        return json.loads(text, parse_float=_parse_float, parse_int=_parse_int, parse_constant=_parse_constant)
    except _NumberError as e:
        pos = text.find(e.literal)
        at = "line {}, column {}: ".format(*_line_col(text, pos)) if pos >= 0 else ""
        raise BadFile(where, f"is not valid {what}: {at}{e.problem}", "write finite numbers") from None
    except json.JSONDecodeError as e:
        hint = "the file looks truncated" if e.pos >= len(text.rstrip()) else "fix the JSON syntax there"
        kind = "JSON" if what == "JSON" else f"JSON ({what})"
        raise BadFile(where, f"is not valid {kind}: line {e.lineno}, column {e.colno}: {e.msg}", hint) from None
    except RecursionError:  # cannot happen within max_depth, kept as a last line of defence
        raise BadFile(where, f"{what} is nested too deeply") from None
    except ValueError as e:  # e.g. Python's limit on integer digits
        raise BadFile(where, f"is not valid {what}: a number cannot be read ({type(e).__name__})") from None


# ==========================================================================================
# Schemas
# ==========================================================================================


class SchemaError(Exception):
    """Raised inside :func:`check`; turned into a :class:`BadFile` naming the file."""

    def __init__(self, path: str, expected: str, found: str, *, message: str | None = None):
        self.text = message or f"expected {expected}, found {found}"
        super().__init__(f"at {path}: {self.text}")
        self.path, self.expected, self.found = path, expected, found


def describe_kind(v: Any) -> str:
    """The JSON kind of ``v`` as a phrase, never its value: "a string", "an object", ..."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, (int, np.integer)):
        return "an integer"
    if isinstance(v, (float, np.floating)):
        return "a number" if math.isfinite(v) else "a non-finite number"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, Mapping):
        return "an object"
    if isinstance(v, (list, tuple)):
        return "an array"
    return f"a {type(v).__name__}"


def _key_path(path: str, key: Any, i: int) -> str:
    """The position of the ``i``-th entry of an object whose keys the file chose: by index, never by name."""
    return f"{path}[key #{i}]"


def _fmt(x: float) -> str:
    return f"{x:g}"


class Schema:
    """Base class: ``validate(value, path)`` raises :class:`SchemaError` or returns the value."""

    expected: str = "a value"

    def validate(self, v: Any, path: str) -> Any:  # pragma: no cover - overridden
        raise NotImplementedError

    def fail(self, v: Any, path: str, expected: str | None = None) -> SchemaError:
        return SchemaError(path, expected or self.expected, describe_kind(v))


class Any_(Schema):
    """Any JSON value (the parse limits still apply)."""

    expected = "any value"

    def validate(self, v: Any, path: str) -> Any:
        return v


class Null(Schema):
    expected = "null"

    def validate(self, v: Any, path: str) -> Any:
        if v is not None:
            raise self.fail(v, path)
        return v


class Bool(Schema):
    expected = "true or false"

    def validate(self, v: Any, path: str) -> Any:
        if not isinstance(v, (bool, np.bool_)):
            raise self.fail(v, path)
        return v


class Num(Schema):
    """A finite number in ``[lo, hi]`` (``lo_open``: ``lo`` excluded); ``integer``: a whole number.

    ``nullable`` also accepts ``null`` (how :func:`~smartshapes.core.io.write_json_atomic` writes
    NaN). Booleans are never numbers.
    """

    def __init__(self, lo: float = -BIG, hi: float = BIG, *, integer: bool = False, lo_open: bool = False, nullable: bool = False):
        self.lo, self.hi, self.integer, self.lo_open, self.nullable = lo, hi, integer, lo_open, nullable
        noun = "an integer" if integer else "a finite number"
        if lo <= -BIG and hi >= BIG:
            rng = ""
        elif hi >= BIG:
            rng = f" {'>' if lo_open else '>='} {_fmt(lo)}"
        elif lo <= -BIG:
            rng = f" <= {_fmt(hi)}"
        else:
            rng = f" in {'(' if lo_open else '['}{_fmt(lo)}, {_fmt(hi)}]"
        self.expected = noun + rng + (" or null" if nullable else "")

    def validate(self, v: Any, path: str) -> Any:
        if v is None and self.nullable:
            return v
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise self.fail(v, path)
        if isinstance(v, (float, np.floating)):
            if not math.isfinite(v):
                raise self.fail(v, path)
            if self.integer and not float(v).is_integer():
                raise SchemaError(path, self.expected, "a number with a fractional part")
        if v < self.lo or v > self.hi or (self.lo_open and v == self.lo):
            raise SchemaError(path, self.expected, "a number out of that range")
        return v

    def validate_many(self, items: Sequence[Any], path: str) -> None:
        """Fast path for long arrays of numbers (worlds, maps, descriptor tables)."""
        types = set(map(type, items))
        if types <= {int, float} and len(items) > 32:
            a = np.asarray(items, dtype=np.float64)
            ok = np.isfinite(a) & (a >= self.lo) & (a <= self.hi)
            if self.lo_open:
                ok &= a != self.lo
            if self.integer and float in types:
                ok &= np.floor(a) == a
            if ok.all():
                return
            i = int(np.flatnonzero(~ok)[0])
            self.validate(items[i], f"{path}[{i}]")
            return
        for i, x in enumerate(items):
            self.validate(x, f"{path}[{i}]")


def Int(lo: int = -(2**53), hi: int = 2**53, *, nullable: bool = False) -> Num:
    """A whole number in ``[lo, hi]`` (``1.0`` counts as whole; ``1.5``, ``"1"`` and ``true`` do not)."""
    return Num(lo, hi, integer=True, nullable=nullable)


class Str(Schema):
    """A string of at most ``max_len`` characters, optionally one of ``choices`` or non-empty."""

    def __init__(self, *, max_len: int = 100_000, choices: Iterable[str] | None = None, nonempty: bool = False):
        self.max_len = max_len
        self.choices = tuple(choices) if choices is not None else None
        self.nonempty = nonempty
        if self.choices is not None:
            self.expected = "one of " + ", ".join(repr(c) for c in self.choices)
        else:
            self.expected = "a non-empty string" if nonempty else "a string"

    def validate(self, v: Any, path: str) -> Any:
        if not isinstance(v, str):
            raise self.fail(v, path)
        if self.choices is not None and v not in self.choices:
            raise SchemaError(path, self.expected, "another string")
        if self.nonempty and not v:
            raise SchemaError(path, self.expected, "an empty string")
        if len(v) > self.max_len:
            raise SchemaError(path, f"a string of at most {self.max_len} characters", f"one of {len(v)}")
        return v


def _length_phrase(min_len: int, max_len: int | None) -> str:
    if max_len is not None and min_len == max_len:
        return f" of {min_len} items"
    if max_len is not None:
        return f" of {min_len}..{max_len} items" if min_len else f" of at most {max_len} items"
    return f" of at least {min_len} items" if min_len else ""


class Arr(Schema):
    """An array whose items all follow ``item``, with ``min_len`` <= length <= ``max_len``."""

    def __init__(self, item: Schema | None = None, *, min_len: int = 0, max_len: int | None = None, length: int | None = None):
        self.item = item or Any_()
        if length is not None:
            min_len = max_len = length
        self.min_len, self.max_len = min_len, max_len
        self.expected = f"an array{_length_phrase(min_len, max_len)}"

    def validate(self, v: Any, path: str) -> Any:
        if not isinstance(v, list):
            raise self.fail(v, path)
        n = len(v)
        if n < self.min_len or (self.max_len is not None and n > self.max_len):
            raise SchemaError(path, self.expected, f"an array of {n} items")
        if isinstance(self.item, Num):
            self.item.validate_many(v, path)
        elif not isinstance(self.item, Any_):
            for i, x in enumerate(v):
                self.item.validate(x, f"{path}[{i}]")
        return v


class Tup(Schema):
    """A fixed-length array whose i-th item follows ``items[i]``."""

    def __init__(self, *items: Schema):
        self.items = items
        self.expected = f"an array of {len(items)} items"

    def validate(self, v: Any, path: str) -> Any:
        if not isinstance(v, list):
            raise self.fail(v, path)
        if len(v) != len(self.items):
            raise SchemaError(path, self.expected, f"an array of {len(v)} items")
        for i, (s, x) in enumerate(zip(self.items, v)):
            s.validate(x, f"{path}[{i}]")
        return v


class Obj(Schema):
    """An object with known ``fields`` (``required`` ones must be present).

    ``extra``: ``None`` ignores unknown keys, ``"forbid"`` refuses them, a :class:`Schema`
    checks their values.
    """

    def __init__(self, fields: Mapping[str, Schema], *, required: Iterable[str] = (), extra: Schema | str | None = None, expected: str | None = None):
        self.fields = dict(fields)
        self.required = tuple(required)
        self.extra = extra
        self.expected = expected or "an object"

    def validate(self, v: Any, path: str) -> Any:
        if not isinstance(v, Mapping):
            raise self.fail(v, path)
        for k in self.required:
            if k not in v:
                raise SchemaError(path, f"{self.expected} with a {k!r} field", f"an object without {k!r}", message=f"missing {k!r} ({self.expected})")
        for i, (k, x) in enumerate(v.items()):
            s = self.fields.get(k)
            if s is None:
                if self.extra == "forbid":
                    known = ", ".join(self.fields)
                    raise SchemaError(_key_path(path, k, i), f"one of the keys {known}", "an unknown key")
                if isinstance(self.extra, Schema):
                    self.extra.validate(x, _key_path(path, k, i))
                continue
            s.validate(x, f"{path}.{k}")
        return v


class Map(Schema):
    """An object with keys of the caller's choosing: every key follows ``key``, every value ``value``."""

    def __init__(self, value: Schema, *, key: Str | None = None, max_len: int | None = None):
        self.value = value
        self.key = key or Str(max_len=1000)
        self.max_len = max_len
        self.expected = "an object" + (f" of at most {max_len} entries" if max_len is not None else "")

    def validate(self, v: Any, path: str) -> Any:
        if not isinstance(v, Mapping):
            raise self.fail(v, path)
        if self.max_len is not None and len(v) > self.max_len:
            raise SchemaError(path, self.expected, f"an object of {len(v)} entries")
        for i, (k, x) in enumerate(v.items()):
            kp = _key_path(path, k, i)
            try:
                self.key.validate(k, kp)
            except SchemaError as e:
                raise SchemaError(kp, f"a key that is {e.expected}", "another key") from None
            self.value.validate(x, kp)
        return v


class OneOf(Schema):
    """The first of ``options`` that accepts the value (the error lists what each expected)."""

    def __init__(self, *options: Schema, expected: str | None = None):
        self.options = options
        self.expected = expected or " or ".join(o.expected for o in options)

    def validate(self, v: Any, path: str) -> Any:
        deepest: SchemaError | None = None
        for o in self.options:
            try:
                return o.validate(v, path)
            except SchemaError as e:
                if e.path != path and (deepest is None or len(e.path) > len(deepest.path)):
                    deepest = e  # the value had the right shape but something inside it was wrong
        if deepest is not None:
            raise deepest
        raise self.fail(v, path)


def Nullable(s: Schema) -> OneOf:
    """``s`` or ``null``."""
    return OneOf(Null(), s, expected=f"{s.expected} or null")


def check(doc: Any, schema: Schema, *, where: str | os.PathLike[str], what: str | None = None, fix: str | None = None) -> Any:
    """Validate ``doc`` against ``schema``; returns ``doc`` or raises :class:`BadFile` naming ``where``.

    The message gives the JSON path (``$.elements[3].x``), what was expected and the kind of
    value found, never the value itself.
    """
    try:
        schema.validate(doc, "$")
    except SchemaError as e:
        head = f"is not a valid {what}: " if what else ""
        raise BadFile(where, f"{head}at {e.path}: {e.text}", fix) from None
    except RecursionError:  # documents are depth-bounded by parse_json; Python objects may not be
        raise BadFile(where, f"is not a valid {what or 'document'}: nested too deeply") from None
    return doc


# ==========================================================================================
# The registry of formats
# ==========================================================================================


@dataclass(frozen=True)
class FormatSpec:
    """A JSON format: its schema, parse limits, a one-line name and how to fix a bad file."""

    schema: Schema
    what: str
    limits: Limits = DEFAULT_LIMITS
    fix: str | None = None


#: ``"format"`` value -> :class:`FormatSpec`; see :mod:`smartshapes.core.schemas`
SCHEMAS: dict[str, FormatSpec] = {}


def register_schema(fmt: str, schema: Schema, *, what: str, limits: Limits = DEFAULT_LIMITS, fix: str | None = None) -> None:
    SCHEMAS[fmt] = FormatSpec(schema, what, limits, fix)


def schema_for(fmt: str) -> FormatSpec | None:
    """The registered spec of a ``"format"`` name (importing the built-in ones on first use)."""
    if not SCHEMAS:
        import smartshapes.core.schemas  # noqa: F401  (fills SCHEMAS)
    return SCHEMAS.get(fmt)


def guarded(where: str | os.PathLike[str], what: str, fn: Callable[[], Any], fix: str | None = None, *, doc: Any = None) -> Any:
    """Run ``fn()`` (a reader's conversion of an already validated document ``doc``) at the boundary.

    Any ``TypeError``/``ValueError``/``KeyError``/... it raises becomes a :class:`BadFile` naming
    ``where`` -- without the exception's text, which may quote the file. A
    :class:`~smartshapes.errors.SmartShapesError` it raises (the reader's own semantic checks:
    "element 3 has type 'x', which is not in 'types'") becomes a :class:`BadFile` of ``where``
    whose message has every string of ``doc`` removed (:func:`redact`).
    """
    from smartshapes.errors import BadInput, SmartShapesError

    where_s = os.fspath(where)
    try:
        return fn()
    except SmartShapesError as e:
        if doc is None:
            raise
        if isinstance(e, BadFile):
            problem = redact(e.problem, doc)
            if problem == e.problem:
                raise
            raise type(e)(e.path, problem, e.fix) from None
        if isinstance(e, BadInput):
            msg = str(e)
            for prefix in (f"{where_s}: ", where_s):
                if msg.startswith(prefix):
                    msg = msg[len(prefix) :]
                    break
            raise BadFile(where, redact(msg, doc), fix) from None
        raise
    except (TypeError, ValueError, KeyError, IndexError, AttributeError, OverflowError, ZeroDivisionError) as e:
        raise BadFile(where, f"is not a valid {what} ({type(e).__name__} while reading its fields)", fix) from None
    except RecursionError:
        raise BadFile(where, f"is not a valid {what}: nested too deeply") from None


# ==========================================================================================
# Redaction
# ==========================================================================================

_REDACTED = "\u2026"  # …
_vocabulary: set[str] | None = None


def _schema_words() -> set[str]:
    """Field names, choices and format names of every registered schema: ours, never the file's."""
    global _vocabulary
    if _vocabulary is None:
        schema_for("smartshapes.world")  # fills SCHEMAS
        words: set[str] = set(SCHEMAS)
        seen: set[int] = set()
        stack: list[Any] = [spec.schema for spec in SCHEMAS.values()]
        while stack:
            sc = stack.pop()
            if id(sc) in seen:
                continue
            seen.add(id(sc))
            if isinstance(sc, Obj):
                words.update(sc.fields)
                words.update(sc.required)
                stack.extend(sc.fields.values())
                if isinstance(sc.extra, Schema):
                    stack.append(sc.extra)
            elif isinstance(sc, Str) and sc.choices:
                words.update(sc.choices)
            for attr in ("item", "value", "inner", "items", "options"):
                sub = getattr(sc, attr, None)
                if isinstance(sub, Schema):
                    stack.append(sub)
                elif isinstance(sub, tuple):
                    stack.extend(x for x in sub if isinstance(x, Schema))
        _vocabulary = words
    return _vocabulary


def doc_strings(doc: Any, *, limit: int = 200_000) -> set[str]:
    """Every string (keys and values) of a JSON document, at most ``limit`` of them."""
    out: set[str] = set()
    stack = [doc]
    while stack and len(out) < limit:
        x = stack.pop()
        if isinstance(x, str):
            out.add(x)
        elif isinstance(x, Mapping):
            out.update(str(k) for k in x.keys())
            stack.extend(x.values())
        elif isinstance(x, (list, tuple)):
            stack.extend(x)
    return out


def redact(message: str, doc: Any) -> str:
    """``message`` with every string of ``doc`` replaced by an ellipsis (our own field names kept).

    Quoted occurrences (``'p7'``, ``"p7"``) go whatever their length; bare ones when they are at
    least 3 characters long and stand as whole words, so the message stays readable.
    """
    strings = doc_strings(doc) - _schema_words()
    hits = [t for t in strings if t and t in message]
    for t in sorted(hits, key=len, reverse=True):
        for q in ("'", '"'):
            message = message.replace(q + t + q, q + _REDACTED + q)
        r = repr(t)
        if r in message:
            message = message.replace(r, "'" + _REDACTED + "'")
        if len(t) >= 3 and t in message:
            message = re.sub(r"(?<![\w])" + re.escape(t) + r"(?![\w])", _REDACTED, message)
    return message
