"""The tool manifest: one declaration per tool, a lazy CLI, and plug-in tools through entry points."""

import importlib
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from smartshapes import manifest
from smartshapes.manifest import ToolSpec

SRC = Path(__file__).resolve().parents[2] / "src"
TOOL_PACKAGES = {"parts", "worldbrush", "grammars", "waterfalls", "fluids", "examples", "distributed", "editor", "demo"}


def _loaded_after(code: str, *, pythonpath: str = str(SRC)) -> dict:
    """Run ``code`` (which calls the CLI) in a fresh interpreter; what it printed last and which modules it loaded."""
    probe = (
        "import json, sys\n"
        + code
        + "\n"
        + textwrap.dedent(f"""
        mods = sorted(sys.modules)
        print(json.dumps({{
            "tools": sorted({{m.split('.')[1] for m in mods if m.startswith('smartshapes.') and m.split('.')[1] in {sorted(TOOL_PACKAGES)!r}}}),
            "heavy": sorted(m for m in ('numpy', 'numba', 'trimesh', 'scipy', 'viser') if m in sys.modules),
        }}))
    """)
    )
    env = {**os.environ, "PYTHONPATH": pythonpath}
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_help_imports_no_tool_and_no_heavy_dependency():
    got = _loaded_after("from smartshapes.cli import main\nmain(['--help'])")
    assert got == {"tools": [], "heavy": []}


def test_a_tool_command_imports_that_tool_only():
    got = _loaded_after("from smartshapes.cli import main\nmain(['grammars', '--help'])")
    assert got["tools"] == ["grammars"]


@pytest.mark.parametrize("tool", ["waterfalls", "fluids"])
def test_a_tool_help_imports_none_of_its_heavy_dependencies(tool):
    """Building the tool's sub-parser imports argparse-level helpers only (issue 16, item 3: <= 0.3 s)."""
    got = _loaded_after(f"from smartshapes.cli import main\ntry:\n    main([{tool!r}, '--help'])\nexcept SystemExit:\n    pass")
    assert got == {"tools": [tool], "heavy": []}


def test_lazy_tool_packages_still_offer_their_names_and_submodules():
    import smartshapes.fluids as fluids
    import smartshapes.waterfalls as waterfalls

    for pkg in (fluids, waterfalls):
        for name in pkg.__all__:
            assert getattr(pkg, name) is not None, (pkg.__name__, name)
        assert set(pkg.__all__) <= set(dir(pkg))
    assert waterfalls.build_scene is importlib.import_module("smartshapes.waterfalls.pipeline").build_scene
    assert fluids.extraction is importlib.import_module("smartshapes.fluids.extraction")
    # the function keeps its name over the submodule of the same name, as with eager imports
    importlib.import_module("smartshapes.fluids.temporality")
    assert callable(fluids.temporality) and fluids.temporality.__module__ == "smartshapes.fluids.temporality"
    with pytest.raises(AttributeError):
        fluids.no_such_name


def test_info_imports_only_the_tool_whose_describer_matches(tmp_path):
    world = tmp_path / "w.json"
    world.write_text(json.dumps({"format": "smartshapes.world", "version": 1, "extent": [0, 3, 0, 2], "elements": []}))
    got = _loaded_after(f"from smartshapes.cli import main\nassert main(['info', {str(world)!r}]) == 0")
    assert "worldbrush" in got["tools"] and not {"parts", "grammars", "waterfalls", "fluids"} & set(got["tools"]), got
    plain = tmp_path / "plain.json"
    plain.write_text(json.dumps({"a": 1}))
    got = _loaded_after(f"from smartshapes.cli import main\nassert main(['info', {str(plain)!r}]) == 0")
    assert not {"parts", "worldbrush", "grammars", "waterfalls", "fluids"} & set(got["tools"])


def test_every_builtin_tool_declares_modules_that_exist():
    from smartshapes import demo
    from smartshapes.editor.pages import registered_pages

    pages = {s.name for s in registered_pages()}
    sections = demo.available_sections()
    for tool in manifest.builtin():
        assert callable(importlib.import_module(tool.cli).register), tool.name
        assert tool.name in sections, tool.name
        assert tool.name in pages, tool.name
        for ref in [*tool.json_formats.values(), *tool.extensions.values()]:
            assert callable(manifest.resolve(ref)), ref
    # the demo keeps its order, the CLI the thesis order
    assert demo.TOOL_PACKAGES == ("worldbrush", "grammars", "parts", "waterfalls", "fluids")
    assert manifest.names(plugins=False) == ["parts", "worldbrush", "grammars", "waterfalls", "fluids"]


def test_the_manifest_describers_are_those_the_tools_register():
    """The tools still register their describers at import (for callers of core.io that import
    them first); the manifest must name the same functions, and every one of them (else
    ``smartshapes info``, which imports no tool first, would not know the format)."""
    from smartshapes.core import io as core_io

    for tool in manifest.builtin():
        importlib.import_module(tool.cli)
    declared = {fmt: ref for tool in manifest.builtin() for fmt, ref in tool.json_formats.items()}
    for fmt, fn in core_io.JSON_DESCRIBERS.items():
        if fmt != "smartshapes.element":
            assert fmt in declared, f"{fmt} is registered in core.io but declared in no ToolSpec"
            assert manifest.resolve(declared[fmt]) is fn, fmt
    assert not core_io.EXTENSION_DESCRIBERS and not core_io.ELEMENT_CHECKS  # all in the manifest


def test_info_on_a_grammar_object_reports_its_grammars_checks_through_the_manifest(tmp_path):
    from smartshapes.cli import main as _  # noqa: F401  (the CLI is importable without any tool)

    assert manifest.element_checks("tree") == "smartshapes.grammars.library:checks_for"
    assert manifest.element_checks("no-such-type") is None
    house = tmp_path / "h.json"
    r = subprocess.run(
        [sys.executable, "-m", "smartshapes", "grammars", "new", "house", "--size", "1", "-o", str(house)],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(SRC)},
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    got = _loaded_after(f"from smartshapes.cli import main\nassert main(['info', '--json', {str(house)!r}]) == 0")
    assert got["tools"] == ["grammars"] or set(got["tools"]) <= {"grammars", "examples"}, got


@pytest.mark.parametrize(
    "kwargs",
    [
        {"name": "Bad", "help": "x"},
        {"name": "info", "help": "x"},
        {"name": "ok", "help": ""},
        {"name": "ok", "help": "two\nlines"},
        {"name": "ok", "help": "x", "cli": "not a module"},
        {"name": "ok", "help": "x", "json_formats": {"f": "nocolon"}},
        {"name": "ok", "help": "x", "extensions": {"STF": "m:f"}},
    ],
)
def test_a_malformed_spec_is_refused(kwargs):
    with pytest.raises(ValueError):
        ToolSpec(**kwargs)


def _plugin(root: Path, entry: str = "myplug.spec:TOOL") -> None:
    pkg = root / "myplug"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "spec.py").write_text(
        textwrap.dedent("""
        from smartshapes.manifest import ToolSpec

        TOOL = ToolSpec("myplug", "a plug-in tool that says hello", cli="myplug.cli",
                        json_formats={"myplug.thing": "myplug.describe:describe"}, extensions={".thg": "myplug.describe:describe_file"})
    """)
    )
    (pkg / "cli.py").write_text(
        textwrap.dedent("""
        def _hello(args):
            print(f"hello {args.who}")
            return 0

        def register(parser):
            sub = parser.add_subparsers(dest="verb", metavar="VERB", required=True)
            p = sub.add_parser("hello", help="say hello")
            p.add_argument("who")
            p.set_defaults(func=_hello)
    """)
    )
    (pkg / "describe.py").write_text(
        textwrap.dedent("""
        def describe(obj, path):
            return {"kind": "thing", "size": obj["size"]}

        def describe_file(path):
            return {"kind": "thing file", "first": path.read_text()[:5]}
    """)
    )
    dist = root / "myplug-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: myplug\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(f"[smartshapes.tools]\nmyplug = {entry}\n")


def _cli(root: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(root), str(SRC)])}
    return subprocess.run([sys.executable, "-m", "smartshapes", *args], capture_output=True, text=True, env=env, timeout=300)


def test_a_plugin_tool_outside_the_package_joins_help_its_command_and_info(tmp_path):
    _plugin(tmp_path)
    r = _cli(tmp_path, "--help")
    assert r.returncode == 0 and "myplug" in r.stdout and "a plug-in tool that says hello" in r.stdout, r.stderr
    r = _cli(tmp_path, "myplug", "hello", "world")
    assert r.returncode == 0 and r.stdout.strip() == "hello world", r.stderr
    thing = tmp_path / "t.json"
    thing.write_text(json.dumps({"format": "myplug.thing", "size": 3}))
    r = _cli(tmp_path, "info", "--json", str(thing))
    assert r.returncode == 0 and json.loads(r.stdout)["kind"] == "thing", r.stderr
    (tmp_path / "t.thg").write_text("abcdefgh")
    r = _cli(tmp_path, "info", "--json", str(tmp_path / "t.thg"))
    assert r.returncode == 0 and json.loads(r.stdout)["first"] == "abcde", r.stderr


def test_a_broken_plugin_is_skipped_with_a_warning(tmp_path):
    _plugin(tmp_path, entry="myplug.missing:TOOL")
    r = _cli(tmp_path, "--help")
    assert r.returncode == 0 and "myplug" not in r.stdout and "worldbrush" in r.stdout
    assert "plug-in tool 'myplug'" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
