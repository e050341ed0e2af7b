"""``smartshapes grammars <verb>``: make, deform, check and export objects with deformation grammars (thesis 3.4).

Each verb parses its arguments, makes one call into :mod:`smartshapes.grammars` and prints or
writes the result. Objects are element JSON files; the input file is never modified (the output
goes to ``-o``, written atomically once the edit has succeeded).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from smartshapes.errors import BadInput
from smartshapes import cli_types as ct

__all__ = ["register"]


def _triple(text: str, flag: str):
    parts = [p for p in text.replace(" ", "").split(",") if p != ""]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise BadInput(f"{flag} expects three numbers X,Y,Z, got {text!r}") from None
    if len(vals) != 3:
        raise BadInput(f"{flag} expects three numbers X,Y,Z, got {len(vals)} in {text!r}")
    return vals


def _load(path: Path, grammar_name: str | None):
    """The object at ``path`` and its grammar (given, or the one made for its root type), checked to match."""
    from smartshapes.errors import BadFile
    from smartshapes.grammars import get_grammar, grammar_for, load_object
    from smartshapes.grammars.library import ROOT_GRAMMAR

    root = load_object(path)
    g = get_grammar(grammar_name or grammar_for(root))
    try:
        g.validate(root, where=str(path))
    except BadInput as exc:
        hint = f"this object's root is a {root.type!r}" + (f"; use --grammar {ROOT_GRAMMAR[root.type]}" if root.type in ROOT_GRAMMAR else "")
        raise BadFile(path, str(exc).split(": ", 1)[-1], hint) from None
    return g, root


def _cmd_new(args: argparse.Namespace) -> int:
    from smartshapes.grammars import save_object
    from smartshapes.grammars.tools import new_object

    root = new_object(args.kind, seed=args.seed, size=args.size, footprint=args.footprint)
    save_object(root, args.output)
    print(f"wrote {args.output}: a {root.type} of {len(root)} elements (seed {args.seed})")
    return 0


def _cmd_deform(args: argparse.Namespace) -> int:
    from smartshapes.grammars import deform, naive_deform, save_object
    from smartshapes.grammars.interpreter import resolve_element
    from smartshapes.grammars.tools import default_radius, tool_deformation

    g, root = _load(args.object, args.grammar)
    element = resolve_element(root, args.element) if args.element else None
    if element is not None:
        at = g.anchor(element)  # --at is ignored when --element is given
    elif args.at is None:
        raise BadInput("give --at X,Y,Z (where the tool grabs the object) or --element ID")
    else:
        at = _triple(args.at, "--at")
    by = _triple(args.by, "--by")
    radius = args.radius if args.radius is not None else default_radius(root, element)
    matrix = None
    if args.matrix:
        try:
            matrix = [float(x) for x in args.matrix.split(",")]
        except ValueError:
            raise BadInput(f"--matrix expects 12 numbers (a 3x4 affine matrix, row by row), got {args.matrix!r}") from None
        if len(matrix) != 12:
            raise BadInput(f"--matrix expects 12 numbers (a 3x4 affine matrix, row by row), got {len(matrix)}")
    d = tool_deformation(args.tool, at, by, radius, matrix=matrix)
    rules_off = [r for r in (args.rules_off or "").split(",") if r.strip()]
    if args.naive:
        out = naive_deform(g, root, d, element=args.element)
        summary = {"naive": True}
    else:
        res = deform(g, root, d, element=args.element, rules_off=rules_off, persistent=args.persistent)
        out = res.root
        summary = res.summary()
    save_object(out, args.output)
    violations = g.checks.violations(out)
    summary.update(
        {
            "grammar": g.name,
            "tool": args.tool,
            "element": args.element,
            "radius": radius,
            "elements": len(out),
            "violations": len(violations),
            "output": str(args.output),
        }
    )
    print(json.dumps(summary, indent=None if args.quiet_json else 1))
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    g, root = _load(args.object, args.grammar)
    v = g.checks.violations(root)
    print(
        json.dumps(
            [
                {
                    "check": x.check,
                    "kind": x.kind,
                    "element": x.element_id,
                    "type": x.element_type,
                    "magnitude": x.magnitude,
                    "tolerance": x.tolerance,
                    "unit": x.unit,
                    "detail": x.detail,
                }
                for x in v
            ],
            indent=1,
        )
    )
    if v:
        print(f"{len(v)} coherency violation(s) under grammar {g.name!r}", file=sys.stderr)
        return 1
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from smartshapes.grammars import load_object
    from smartshapes.grammars.render import export_object

    root = load_object(args.object)
    p = export_object(root, args.output)
    print(f"wrote {p}")
    return 0


def _cmd_rules(args: argparse.Namespace) -> int:
    from smartshapes.grammars import get_grammar

    d = get_grammar(args.name).describe()
    if args.json:
        print(json.dumps(d, indent=1))
        return 0
    print(f"{d['name']}: {d['doc']}")
    for r in d["rules"]:
        keys = f"({'/'.join(r['types'])}, {'/'.join(r['kinds'])}, {'/'.join(r['relations'])})"
        print(f"  {'on ' if r['enabled'] else 'off'} {r['name']:<28} {keys:<44} {r['doc'].splitlines()[0] if r['doc'] else ''}")
    return 0


def register(parser: argparse.ArgumentParser) -> None:
    """Add the ``grammars`` verbs to the tool's sub-parser."""
    from smartshapes.grammars.library import GRAMMARS
    from smartshapes.grammars.tools import KINDS, TOOLS

    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    parser.set_defaults(func=lambda a: (parser.print_help(), 0)[1])

    p = sub.add_parser("new", help="make an example object (procedural, deterministic under --seed) as element JSON")
    p.add_argument("kind", choices=sorted(KINDS), help="; ".join(f"{k}: --size counts {v[0]}" for k, v in KINDS.items()))
    p.add_argument("--seed", type=ct.seed(), default=0, help="random seed (same seed, same object; default 0)")
    p.add_argument(
        "--size", type=ct.count(100_000), default=None, help="how big (see kind); defaults: " + ", ".join(f"{k} {v[1]}" for k, v in KINDS.items())
    )
    p.add_argument(
        "--footprint",
        choices=("rect", "L", "T", "U"),
        default=None,
        help="house only: the ground plan, a rectangle or an orthogonal L, T or U (default rect)",
    )
    p.add_argument("-o", "--output", type=Path, required=True, help="OBJ.json to write")
    p.set_defaults(func=_cmd_new)

    p = sub.add_parser("deform", help="apply one edit, interpreted by the grammar's rules so the object stays coherent (or --naive)")
    p.add_argument("object", type=Path, help="OBJ.json (element JSON; never modified)")
    p.add_argument(
        "--grammar", choices=sorted(GRAMMARS), default=None, help="grammar interpreting the edit (default: the one made for the object's root type)"
    )
    p.add_argument(
        "--tool",
        choices=TOOLS,
        required=True,
        help="sculpt: brush drag; affine: shear-stretch (or --matrix); translate; scale (--by = factors); radius (drag up thickens); color (--by = RGB)",
    )
    p.add_argument("--element", default=None, help="id of the element edited locally (then --at is its anchor and is ignored)")
    p.add_argument("--at", default=None, type=ct.vector_text(3, bound=1e6), help="X,Y,Z where the tool grabs the object (m)")
    p.add_argument(
        "--by", required=True, type=ct.vector_text(3, bound=1e6, names="DX,DY,DZ"), help="DX,DY,DZ: the drag (m), or scale factors, or an RGB colour"
    )
    p.add_argument("--radius", type=ct.positive(hi=1e6), default=None, help="brush falloff radius R (m); default a fifth of the object's size")
    p.add_argument(
        "--matrix",
        default=None,
        type=ct.vector_text(12, bound=1e6, names="a 3x4 matrix, row by row"),
        help="affine tool: 12 numbers, a 3x4 matrix row by row",
    )
    p.add_argument("--persistent", action="store_true", help="tag the edited element persistent: later global edits keep its shape")
    p.add_argument(
        "--rules-off", default="", help="comma-separated rule names to switch off for this edit ('smartshapes grammars rules NAME' lists them)"
    )
    p.add_argument("--naive", action="store_true", help="the same edit without any grammar (each element deformed on its own), for comparison")
    p.add_argument("--quiet-json", action="store_true", help="print the summary on one line")
    p.add_argument("-o", "--output", type=Path, required=True, help="OUT.json to write")
    p.set_defaults(func=_cmd_deform)

    p = sub.add_parser("check", help="print the object's coherency violations as JSON; exit 1 if there are any")
    p.add_argument("object", type=Path, help="OBJ.json")
    p.add_argument("--grammar", choices=sorted(GRAMMARS), default=None, help="grammar whose checks to run (default: the one made for the object)")
    p.set_defaults(func=_cmd_check)

    p = sub.add_parser("export", help="write the object's meshes as GLB (with colours) or OBJ")
    p.add_argument("object", type=Path, help="OBJ.json")
    p.add_argument("-o", "--output", type=Path, required=True, help="OUT.glb or OUT.obj")
    p.set_defaults(func=_cmd_export)

    p = sub.add_parser("rules", help="list a grammar's rules: name, (element type, deformation, relation), on/off, meaning")
    p.add_argument("name", choices=sorted(GRAMMARS), help="grammar")
    p.add_argument("--json", action="store_true", help="the full description as JSON (types, rules, checks)")
    p.set_defaults(func=_cmd_rules)
