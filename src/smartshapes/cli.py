"""The ``smartshapes`` command: ``demo``, ``edit``, ``info`` and one group of verbs per tool.

The CLI is argument parsing plus one call into a tool's API plus output; it holds no method
logic. The tools are those of the manifest (:mod:`smartshapes.manifest`: the built-in ones and
the plug-ins of the ``smartshapes.tools`` entry-point group). Each adds its verbs with the
``register(parser)`` of the CLI module its :class:`~smartshapes.manifest.ToolSpec` names (an
``argparse`` sub-parser to fill); a verb's handler is stored as ``func`` and receives the parsed
arguments. The top-level parser is built from the manifest alone: a command line imports only
the tool it names (``smartshapes --help``, ``demo``, ``edit`` and ``info`` import none). Options
are parsed by :mod:`smartshapes.cli_types` (finite, bounded, integer where it must be;
``--at -1.5,0,2`` is a value). Any :class:`~smartshapes.errors.SmartShapesError` or
environment error (disk full, permission denied) becomes one line on stderr and exit code 2; any
other exception one line with "please report" and exit code 3 (``-vv`` shows the traceback); a
closed output pipe exits quietly (141); Ctrl-C exits with 130.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from smartshapes import __version__, cli_types, manifest
from smartshapes.errors import SmartShapesError

__all__ = ["main", "build_parser", "TOOLS"]

log = logging.getLogger("smartshapes")

#: (group name, thesis section, the concept in one line) of the built-in tools, read from the manifest
TOOLS: list[tuple[str, str, str]] = [(t.name, t.section, t.help) for t in manifest.builtin()]


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (sub-parsers inherit the class)."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


class _Formatter(argparse.RawDescriptionHelpFormatter):
    def __init__(self, prog: str) -> None:
        super().__init__(prog, max_help_position=32)


def _add_seed(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=cli_types.seed(), default=0, help="random seed: the same seed gives the same result (default 0)")


def build_parser(only: str | None = None, *, load_tools: bool = True) -> argparse.ArgumentParser:
    """The full argument parser, tool groups included.

    With ``only`` (the tool a command line names), the other tools get their one-line entry
    but their CLI modules are not imported: a command pays for its own tool's imports only.
    With ``load_tools=False`` (and no ``only``) no tool's CLI module is imported at all (what
    ``smartshapes --help``, ``demo``, ``edit`` and ``info`` need).
    """
    parser = _Parser(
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
    p.add_argument(
        "file", nargs="?", type=Path, default=None, help="file to open in that page (the page must read its type; the error says which pages do)"
    )
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=cli_types.port(), default=8080, help="port to listen on (default 8080)")
    p.add_argument(
        "--root",
        type=Path,
        default=None,
        help="working folder: Open and Save in the browser reach files inside it only (default: the current folder)",
    )
    p.add_argument(
        "--shared", action="store_true", help="one session for every browser tab (collaboration); by default each tab has its own documents and undo"
    )
    p.add_argument(
        "--library",
        type=Path,
        default=None,
        help="LDraw library folder (holding parts/ and p/) for the Parts page (default: $LDRAWDIR, else the folder above each model)",
    )
    p.add_argument(
        "--job-timeout",
        type=cli_types.positive(hi=7 * 86400.0, what="a number of seconds"),
        default=None,
        metavar="SECONDS",
        help="stop any editor job (one click or drag) running longer than this (default 120)",
    )
    p.set_defaults(func=_cmd_edit)

    p = sub.add_parser("info", help="say what a file is: mesh stats, heightmap stats, sequence frame count", formatter_class=_Formatter)
    p.add_argument("file", type=Path, help="a mesh, heightmap, mesh-sequence folder or smartshapes JSON")
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")
    p.set_defaults(func=_cmd_info)

    # a command naming a built-in tool needs no entry-point look-up for the plug-ins' one-line entries
    listed = manifest.builtin() if only is not None and only in manifest.names(plugins=False) else manifest.tools()
    for tool in listed:
        tp = sub.add_parser(tool.name, help=tool.summary, description=f"{tool.summary}.", formatter_class=_Formatter)
        if (only is not None and tool.name != only) or (only is None and not load_tools):
            continue
        mod = _import_tool_cli(tool)
        if mod is not None:
            mod.register(tp)
        else:
            tp.set_defaults(func=lambda args, _p=tp: (_p.print_help(), 0)[1])
    _harden(parser)
    return parser


def _import_tool_cli(tool: manifest.ToolSpec):
    """The tool's CLI module, or None when the tool (or its CLI module) is not there."""
    if tool.cli is None:
        return None
    try:
        return importlib.import_module(tool.cli)
    except ModuleNotFoundError as exc:
        if not manifest.is_absent(tool.cli, exc):
            raise  # a real import error inside the tool's CLI module (or a missing dependency)
        return None


def _harden(parser: argparse.ArgumentParser) -> None:
    """Every option finite and bounded, coordinates with a minus sign read as values (cli_types)."""
    from smartshapes.cli_types import accept_negative_numbers, bounded_default, walk_actions

    for _, action in walk_actions(parser):
        if action.type in (int, float):  # a safety net: every option should use a cli_types type
            action.type = bounded_default(action.type)
    accept_negative_numbers(parser)


# --- built-in commands ---------------------------------------------------------------------------
def _cmd_demo(args: argparse.Namespace) -> int:
    from smartshapes.demo import run_demo

    index = run_demo(args.out, seed=args.seed, progress=not args.quiet)
    print(f"smartshapes demo: results in {Path(index).parent.resolve()}")
    print(f"open {Path(index).resolve()} in a browser to see the gallery")
    return 0


def _cmd_edit(args: argparse.Namespace) -> int:
    from smartshapes.editor import serve
    from smartshapes.editor.jobs import DEFAULT_BUDGET

    token = os.environ.get("SMARTSHAPES_EDITOR_TOKEN") or None  # for scripts that must know the URL in advance
    serve(
        tool=args.tool,
        path=args.file,
        host=args.host,
        port=args.port,
        root=args.root,
        token=token,
        shared=args.shared,
        library=args.library,
        budget=args.job_timeout or DEFAULT_BUDGET,
    )
    return 0


def _cmd_info(args: argparse.Namespace) -> int:
    from smartshapes.core import io as core_io

    d = core_io.describe(args.file)  # imports only the tool whose describer the file needs (manifest)
    print(json.dumps(d, indent=2) if args.json else core_io.format_description(d))
    return 0


# --- entry point ---------------------------------------------------------------------------------
#: where the "please report" line sends people
REPORT_URL = "https://github.com/smartshapes/smartshapes/issues"
EXIT_INTERNAL = 3
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, what `yes | head -1` gives


def _where(exc: BaseException) -> str:
    """``module:function:line`` of the innermost smartshapes frame of a traceback (no message text)."""
    import traceback

    frames = traceback.extract_tb(exc.__traceback__)
    mine = [f for f in frames if "smartshapes" in f.filename.replace("\\", "/")] or frames
    if not mine:
        return "?"
    f = mine[-1]
    name = Path(f.filename).stem
    return f"{name}.{f.name}:{f.lineno}"


def _silence_stdout() -> None:
    """After a broken pipe: point stdout at /dev/null so the interpreter's final flush is quiet."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass


def _os_error_line(exc: OSError) -> str:
    what = exc.strerror or type(exc).__name__
    names = [n for n in (exc.filename, getattr(exc, "filename2", None)) if n]
    return f"{' -> '.join(map(str, names))}: {what}" if names else what


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code.

    0 ok; 1 a check found problems; 2 a user or environment error (bad file, bad option, disk
    full, permission denied), as one line on stderr; 3 an internal error -- one line naming the
    exception's type and where it happened, plus "please report" (``-vv`` prints the traceback);
    130 interrupted; 141 the reader of our output went away (``smartshapes info F | head -1``),
    quietly.
    """
    verbose = 0
    try:
        argv = list(sys.argv[1:] if argv is None else argv)
        first = next((a for a in argv if not a.startswith("-")), None)
        tool = manifest.get(first) if first is not None else None
        parser = build_parser(only=tool.name if tool is not None else None, load_tools=False)
        args = parser.parse_args(argv)
        verbose = args.verbose
        level = logging.WARNING - 10 * min(args.verbose, 2)
        logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
        if args.quiet:
            from smartshapes.core.progress import set_quiet

            set_quiet(True)
        if not getattr(args, "func", None):
            parser.print_help()
            code = 0
        else:
            code = int(args.func(args) or 0)
        sys.stdout.flush()  # a broken pipe shows up here, not in the interpreter's exit
        return code
    except SystemExit as exc:  # argparse: --help, --version (0) and option errors (2, one line on stderr)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    except SmartShapesError as exc:
        if verbose >= 2:
            import traceback

            traceback.print_exc()
        print(f"smartshapes: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("smartshapes: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except MemoryError:
        print("smartshapes: error: out of memory (the input or an option asks for more than this machine has)", file=sys.stderr)
        return 2
    except OSError as exc:  # the environment: disk full, permission denied, read-only folder ...
        if verbose >= 2:
            import traceback

            traceback.print_exc()
        print(f"smartshapes: error: {_os_error_line(exc)}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:  # an environment without smartshapes's dependencies, else a bug
        line = _missing_dependency_line(exc)
        if line is None:
            return _internal(exc, verbose)
        print(f"smartshapes: error: {line}", file=sys.stderr)
        return 2
    except Exception as exc:  # a bug: one line, never the exception's text (it may quote a file)
        return _internal(exc, verbose)


#: top-level modules of the dependencies in pyproject.toml -> the package to install
_DEPENDENCIES = {
    "numpy": "numpy",
    "scipy": "scipy",
    "trimesh": "trimesh",
    "networkx": "networkx",
    "shapely": "shapely",
    "numba": "numba",
    "PIL": "pillow",
    "tifffile": "tifffile",
    "matplotlib": "matplotlib",
    "viser": "viser",
    "tqdm": "tqdm",
    "rich": "rich",
}
#: modules of the optional extras -> the extra that brings them
_EXTRAS = {"dask": "dask", "distributed": "dask", "playwright": "test", "ot": "test"}


def _missing_dependency_line(exc: ModuleNotFoundError) -> str | None:
    """The one-line message for a dependency missing from this Python, or None (a module of ours: a bug)."""
    top = (exc.name or "").split(".")[0]
    if top in _DEPENDENCIES:
        how = f"pip install {_DEPENDENCIES[top]} (or install smartshapes with its dependencies: pip install .)"
    elif top in _EXTRAS:
        how = f'pip install "smartshapes[{_EXTRAS[top]}]"'
    else:
        return None
    return f"the package {top!r} is not installed in this Python ({sys.executable}); {how}"


def _internal(exc: BaseException, verbose: int) -> int:
    """A bug: exit code 3 and one line naming the exception's type and where, never its text (it may quote a file)."""
    if verbose >= 2:
        import traceback

        traceback.print_exception(exc)
    hint = "" if verbose >= 2 else " (run again with -vv for the traceback)"
    print(f"smartshapes: internal error: {type(exc).__name__} in {_where(exc)}; please report it at {REPORT_URL}{hint}", file=sys.stderr)
    return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
