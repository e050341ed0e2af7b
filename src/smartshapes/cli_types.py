"""The argparse types of every smartshapes option: finite, bounded, integer where it must be.

Every numeric option of every verb is parsed by one of these (a test walks the whole parser and
fails on an option left with a bare ``int`` or ``float``). A bad value stops argparse with one
line naming the option and the accepted range (exit 2), before any work starts::

    smartshapes: error: argument --spacing: must be a number in (1e-06, 1e+09], got '1e-12'

The value shown is what the user typed on the command line, never file contents.

Coordinates (``--at -1.5,0,2``, ``--rect -1,0,2,3``) start with a minus sign; argparse would take
them for options, so :func:`accept_negative_numbers` makes every parser read ``-<digit>`` and
``-.<digit>`` as values (:func:`smartshapes.cli.build_parser` applies it to the whole tree).

Types that check a comma-separated text (``vector_text``, ``points_text``, ...) return the text
itself once it is valid, so the verbs keep parsing it as they always did.

Examples
--------
>>> positive(hi=10)("2.5")
2.5
>>> integer(1, 64)("0")
Traceback (most recent call last):
...
argparse.ArgumentTypeError: must be an integer in 1..64, got '0'
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable
from typing import Any

__all__ = [
    "handler",
    "COORD",
    "finite",
    "positive",
    "nonnegative",
    "fraction",
    "integer",
    "count",
    "seed",
    "workers",
    "port",
    "vector",
    "vector_text",
    "points_text",
    "frames_slice",
    "size_wxh",
    "positive_or_auto",
    "accept_negative_numbers",
    "bounded_default",
    "NEGATIVE_NUMBER",
]

#: largest |coordinate| an option accepts (the same bound as file readers, smartshapes.core.validate.COORD)
COORD = 1e9

#: what argparse reads as a (negative) number rather than an option: -1, -1.5, -.5, -1,2,3, -1e3
NEGATIVE_NUMBER = re.compile(r"^-\.?\d")


def _fmt(x: float) -> str:
    return f"{x:g}"


def _named(fn: Callable[[str], Any], name: str, help_range: str) -> Callable[[str], Any]:
    fn.__name__ = name  # argparse names the type in "invalid <name> value" messages
    fn.range = help_range  # type: ignore[attr-defined]
    return fn


def _float(text: str) -> float | None:
    try:
        v = float(text)
    except (TypeError, ValueError):
        return None
    return v


def finite(lo: float = -COORD, hi: float = COORD, *, lo_open: bool = False, hi_open: bool = False, what: str = "a number") -> Callable[[str], float]:
    """A finite float in ``[lo, hi]`` (``lo_open``/``hi_open`` exclude the ends)."""
    rng = f"{'(' if lo_open else '['}{_fmt(lo)}, {_fmt(hi)}{')' if hi_open else ']'}"

    def parse(text: str) -> float:
        v = _float(text)
        if v is None or not math.isfinite(v) or v < lo or v > hi or (lo_open and v == lo) or (hi_open and v == hi):
            raise argparse.ArgumentTypeError(f"must be {what} in {rng}, got {text!r}")
        return v

    return _named(parse, "number", rng)


def positive(lo: float = 0.0, hi: float = COORD, *, what: str = "a number") -> Callable[[str], float]:
    """A finite float in ``(lo, hi]`` -- lengths, radii, scales (``lo`` > 0 bounds tiny values too)."""
    return finite(lo, hi, lo_open=True, what=what)


def nonnegative(hi: float = COORD) -> Callable[[str], float]:
    """A finite float in ``[0, hi]``."""
    return finite(0.0, hi)


def fraction(*, hi_open: bool = False) -> Callable[[str], float]:
    """A finite float in ``[0, 1]`` (``[0, 1)`` with ``hi_open``)."""
    return finite(0.0, 1.0, hi_open=hi_open)


def integer(lo: int, hi: int) -> Callable[[str], int]:
    """A whole number in ``lo..hi`` (decimal digits only: no ``1.5``, ``1e3`` or ``nan``)."""

    def parse(text: str) -> int:
        s = str(text).strip()
        if not re.fullmatch(r"[+-]?\d{1,20}", s) or not lo <= int(s) <= hi:
            raise argparse.ArgumentTypeError(f"must be an integer in {lo}..{hi}, got {text!r}")
        return int(s)

    return _named(parse, "integer", f"{lo}..{hi}")


def count(hi: int, *, lo: int = 1) -> Callable[[str], int]:
    """A count ``lo..hi`` (default at least 1)."""
    return integer(lo, hi)


def seed() -> Callable[[str], int]:
    """A random seed: ``0..2**63-1`` (numpy refuses negative seeds)."""
    return integer(0, 2**63 - 1)


def workers() -> Callable[[str], int]:
    """A number of worker processes, ``1..1024``."""
    return integer(1, 1024)


def port() -> Callable[[str], int]:
    """A TCP port, ``0..65535`` (0: any free port)."""
    return integer(0, 65535)


def _numbers(text: str) -> list[float] | None:
    parts = [p for p in str(text).replace(" ", "").split(",")]
    if not parts or any(p == "" for p in parts):
        return None
    out = []
    for p in parts:
        v = _float(p)
        if v is None:
            return None
        out.append(v)
    return out


def vector(n: int, *, bound: float = COORD, names: str | None = None) -> Callable[[str], tuple[float, ...]]:
    """``n`` comma-separated finite numbers with ``|v| <= bound``, as a tuple."""
    label = names or ",".join("XYZW"[i] if i < 4 else f"V{i}" for i in range(n))

    def parse(text: str) -> tuple[float, ...]:
        vals = _numbers(text)
        if vals is None or len(vals) != n or not all(math.isfinite(v) and abs(v) <= bound for v in vals):
            word = {2: "two", 3: "three", 4: "four"}.get(n, str(n))
            raise argparse.ArgumentTypeError(f"expected {word} numbers {label} (finite, comma-separated, each within +-{_fmt(bound)}), got {text!r}")
        return tuple(vals)

    return _named(parse, f"{n} numbers", label)


def vector_text(n: int, *, bound: float = COORD, names: str | None = None) -> Callable[[str], str]:
    """As :func:`vector`, but returns the text (for verbs that parse it themselves)."""
    check = vector(n, bound=bound, names=names)

    def parse(text: str) -> str:
        check(text)
        return text

    return _named(parse, f"{n} numbers", getattr(check, "range", ""))


def points_text(*, min_points: int = 1, max_points: int = 100_000, bound: float = COORD) -> Callable[[str], str]:
    """Points ``'x,y x,y ...'`` (spaces or semicolons between points), each finite within ``bound``; returns the text."""

    def parse(text: str) -> str:
        pts = [p for p in re.split(r"[;\s]+", str(text).strip()) if p]
        ok = min_points <= len(pts) <= max_points
        for p in pts if ok else ():
            vals = _numbers(p)
            if vals is None or len(vals) != 2 or not all(math.isfinite(v) and abs(v) <= bound for v in vals):
                ok = False
                break
        if not ok:
            raise argparse.ArgumentTypeError(
                f"must be {min_points}..{max_points} points 'x,y x,y ...' with finite coordinates within +-{_fmt(bound)}, got {text!r}"
            )
        return text

    return _named(parse, "points", "x,y x,y ...")


def frames_slice(*, max_index: int = 10**7) -> Callable[[str], str]:
    """A Python slice ``A``, ``A:B`` or ``A:B:STEP`` of frame indices (STEP not 0); returns the text."""

    def parse(text: str) -> str:
        parts = str(text).split(":")
        ok = 1 <= len(parts) <= 3 and (len(parts) > 1 or parts[0].strip() != "")
        vals: list[int | None] = []
        for p in parts if ok else ():
            p = p.strip()
            if p == "":
                vals.append(None)
            elif re.fullmatch(r"[+-]?\d{1,12}", p) and abs(int(p)) <= max_index:
                vals.append(int(p))
            else:
                ok = False
        if ok and len(vals) == 3 and vals[2] == 0:
            raise argparse.ArgumentTypeError(f"the STEP of A:B:STEP cannot be 0, got {text!r}")
        if not ok:
            raise argparse.ArgumentTypeError(f"must be A, A:B or A:B:STEP (a Python slice of frame indices, |index| <= {max_index}), got {text!r}")
        return text

    return _named(parse, "slice", "A:B[:STEP]")


def positive_or_auto(lo: float = 0.0, hi: float = COORD) -> Callable[[str], str]:
    """``auto`` or a finite number in ``(lo, hi]``; returns the text."""
    check = positive(lo, hi)

    def parse(text: str) -> str:
        if str(text).strip().lower() != "auto":
            try:
                check(text)
            except argparse.ArgumentTypeError:
                raise argparse.ArgumentTypeError(f"must be 'auto' or a number in ({_fmt(lo)}, {_fmt(hi)}], got {text!r}") from None
        return text

    return _named(parse, "number or auto", "auto|(lo, hi]")


def size_wxh(*, lo: int = 8, hi: int = 8192) -> Callable[[str], str]:
    """An image size ``WxH`` in pixels, each side in ``lo..hi``; returns the text."""

    def parse(text: str) -> str:
        m = re.fullmatch(r"\s*(\d{1,6})\s*[xX]\s*(\d{1,6})\s*", str(text))
        if not m or not all(lo <= int(g) <= hi for g in m.groups()):
            raise argparse.ArgumentTypeError(f"must be WxH in pixels, each side in {lo}..{hi}, got {text!r}")
        return text

    return _named(parse, "size", "WxH")


def handler(ref: str) -> Callable[[argparse.Namespace], int]:
    """A verb's handler given as ``"module:function"``, imported when the verb runs.

    For a verb whose code lives in a layer above the tool that registers it (the example-data
    verbs, in :mod:`smartshapes.examples.verbs`): the tool's sub-parser names the handler without
    importing it, so the tool does not depend on that layer and ``--help`` imports nothing more.
    """
    module, _, name = ref.partition(":")

    def run(args: argparse.Namespace) -> int:
        import importlib

        fn: Callable[[argparse.Namespace], int] = getattr(importlib.import_module(module), name)
        return fn(args)

    run.__qualname__ = run.__name__ = name
    run.__module__ = module
    return run


def bounded_default(t: Any) -> Any:
    """The safety net for an option declared with a bare ``int``/``float``: the same, finite and bounded."""
    if t is float:
        return finite(-1e12, 1e12)
    if t is int:
        return integer(-(2**63), 2**63 - 1)
    return t


def accept_negative_numbers(parser: argparse.ArgumentParser) -> None:
    """Make ``parser`` and all its sub-parsers read ``-1.5,0,2`` as a value, not as an option (issue 18)."""
    seen: set[int] = set()
    stack = [parser]
    while stack:
        p = stack.pop()
        if id(p) in seen:
            continue
        seen.add(id(p))
        p._negative_number_matcher = NEGATIVE_NUMBER
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                stack.extend(a.choices.values())


def walk_actions(parser: argparse.ArgumentParser):
    """Yield ``(prog, action)`` for every argument of ``parser`` and its sub-parsers."""
    seen: set[int] = set()
    stack = [parser]
    while stack:
        p = stack.pop()
        if id(p) in seen:
            continue
        seen.add(id(p))
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                stack.extend(a.choices.values())
            else:
                yield p.prog, a
