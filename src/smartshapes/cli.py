"""The ``smartshapes`` command: ``demo``, ``edit``, ``info`` and one group of verbs per tool.

The CLI is argument parsing plus one call into a tool's API plus output; it holds no method
logic. Each tool adds its verbs by providing ``smartshapes.<tool>.cli.register(parser)`` (an
``argparse`` sub-parser to fill); a verb's handler is stored as ``func`` and receives the parsed
arguments. Any :class:`~smartshapes.errors.SmartShapesError` becomes one line on stderr and exit
code 2; Ctrl-C exits with 130.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from smartshapes import __version__
from smartshapes.errors import SmartShapesError

__all__ = ["main", "build_parser", "TOOLS"]

log = logging.getLogger("smartshapes")

#: (group name, thesis section, the concept in one line)
TOOLS: list[tuple[str, str, str]] = [
    ("parts", "3.2", "swap replaceable substructures between segmented 3D assemblies (shape graphs, matching cuts)"),
    ("worldbrush", "3.3", "learn distribution 'colors' (PCF/GCF/MCF) from a 2D world and paint new distributions"),
    ("grammars", "3.4", "sculpt hierarchical objects whose deformation rules keep them coherent"),
    ("waterfalls", "4.2", "draw river and waterfall networks over a terrain; flows, meshes and carved terrain follow"),
    ("fluids", "4.3", "extract space-time features from liquid mesh sequences; copy, edit and paste them"),
]


class _Formatter(argparse.RawDescriptionHelpFormatter):
    def __init__(self, prog: str) -> None:
        super().__init__(prog, max_help_position=32)


def _add_seed(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=int, default=0, help="random seed: the same seed gives the same result (default 0)")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The full argument parser, tool groups included.

    With ``only`` (the tool a command line names), the other tools get their one-line entry
    but their CLI modules are not imported: a command pays for its own tool's imports only.
    """
    parser = argparse.ArgumentParser(
        prog="smartshapes",
        formatter_class=_Formatter,
        description=(
            "Interactive design of complex objects and animations that keep their coherency "
            "(after U. Vimont's 2016 thesis).\n\n"
            "A complex object is a hierarchy of typed elements; its coherency is what makes it "
            "look like what it is (branches attached, walls orthogonal, flows conserved)."
        ),
        epilog="Run 'smartshapes demo' for a tour, 'smartshapes edit' for the browser editor.",
    )
    parser.add_argument("--version", action="version", version=f"smartshapes {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="log more (-v info, -vv debug)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("demo", help="run every tool on generated example data and write a gallery", formatter_class=_Formatter)
    p.add_argument("--out", "-o", type=Path, default=Path("smartshapes-demo"), help="output folder (default ./smartshapes-demo)")
    _add_seed(p)
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("edit", help="open the browser editor (a local viser server)", formatter_class=_Formatter)
    p.add_argument("tool", nargs="?", default=None, help="page to open first (home, tree, terrain, or a tool name)")
    p.add_argument("file", nargs="?", type=Path, default=None, help="file to open in that page")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=int, default=8080, help="port to listen on (default 8080)")
    p.set_defaults(func=_cmd_edit)

    p = sub.add_parser("info", help="say what a file is: mesh stats, heightmap stats, sequence frame count", formatter_class=_Formatter)
    p.add_argument("file", type=Path, help="a mesh, heightmap, mesh-sequence folder or smartshapes JSON")
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")
    p.set_defaults(func=_cmd_info)

    for name, section, concept in TOOLS:
        tp = sub.add_parser(name, help=f"{concept} (thesis {section})", description=f"{concept} (thesis {section}).", formatter_class=_Formatter)
        if only is not None and name != only:
            continue
        try:
            mod = importlib.import_module(f"smartshapes.{name}.cli")
        except ModuleNotFoundError as exc:
            if exc.name not in (f"smartshapes.{name}.cli", f"smartshapes.{name}"):
                raise  # a real import error inside the tool's CLI module
            mod = None
        if mod is not None:
            mod.register(tp)
        else:
            tp.set_defaults(func=lambda args, _p=tp: (_p.print_help(), 0)[1])
    return parser


# --- built-in commands ---------------------------------------------------------------------------
def _cmd_demo(args: argparse.Namespace) -> int:
    from smartshapes.demo import run_demo

    index = run_demo(args.out, seed=args.seed, progress=not args.quiet)
    print(f"smartshapes demo: results in {Path(index).parent.resolve()}")
    print(f"open {Path(index).resolve()} in a browser to see the gallery")
    return 0


def _cmd_edit(args: argparse.Namespace) -> int:
    from smartshapes.editor import serve

    serve(tool=args.tool, path=args.file, host=args.host, port=args.port)
    return 0


def _cmd_info(args: argparse.Namespace) -> int:
    from smartshapes.core.io import describe, format_description

    d = describe(args.file)
    print(json.dumps(d, indent=2) if args.json else format_description(d))
    return 0


# --- entry point ---------------------------------------------------------------------------------
def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (0 ok, 2 user error, 130 interrupted)."""
    words = list(sys.argv[1:] if argv is None else argv)
    command = next((w for w in words if not w.startswith("-")), None)
    parser = build_parser(only=command if command in {t[0] for t in TOOLS} else None)
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    if args.quiet:
        from smartshapes.core.progress import set_quiet

        set_quiet(True)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except SmartShapesError as exc:
        print(f"smartshapes: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("smartshapes: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
