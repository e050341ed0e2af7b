"""The tool manifest: every tool declares once what it offers (CLI group, demo, editor page, files).

A :class:`ToolSpec` names, by module path only, what a tool plugs into the shell:

* ``cli``: a module with ``register(parser)`` that fills the ``smartshapes <name>`` sub-parser
  (imported only when a command line names the tool, so ``smartshapes --help`` imports no tool);
* ``demo``: a module whose import registers its ``smartshapes demo`` sections
  (:func:`smartshapes.demo.register_section`), run in ``demo_order``;
* ``editor``: a module whose import registers its editor page
  (:func:`smartshapes.editor.pages.register_page`);
* ``json_formats`` / ``extensions``: the describers ``smartshapes info`` uses for the JSON files
  whose ``"format"`` field it names, and for the file extensions of its own binary formats, as
  ``"module:function"`` with ``function(obj, path)`` resp. ``function(path)`` returning a dict
  (:func:`smartshapes.core.io.describe` imports only the describer that matches the file);
* ``element_checks``: for the complex objects (``smartshapes.element`` files) whose root type it
  makes, ``"module:function"`` with ``function(root) -> CoherencyChecks``, the checks ``info``
  reports.

This module imports nothing but the standard library (it sits below every layer that reads
it: ``core.io`` for the describers, the CLI, the demo and the editor), and names no tool's code
other than by string.

The built-in tools are :data:`BUILTIN`. A tool outside the package declares a ``ToolSpec`` in
its own (light) module and publishes it under the entry-point group ``smartshapes.tools``; in
its ``pyproject.toml``::

    [project.entry-points."smartshapes.tools"]
    mytool = "mytool.spec:TOOL"

where ``mytool/spec.py`` holds ``TOOL = ToolSpec("mytool", "what it does in one line",
cli="mytool.cli")``. A plug-in that cannot be loaded, is not a ``ToolSpec`` or takes a name
already in use is skipped with a warning (the rest of the CLI keeps working).
"""

from __future__ import annotations

import logging
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

__all__ = [
    "ToolSpec",
    "BUILTIN",
    "ENTRY_POINT_GROUP",
    "RESERVED",
    "tools",
    "builtin",
    "get",
    "names",
    "json_describer",
    "extension_describers",
    "element_checks",
    "is_absent",
    "resolve",
]

log = logging.getLogger("smartshapes")

#: the entry-point group a plug-in tool publishes its :class:`ToolSpec` under
ENTRY_POINT_GROUP = "smartshapes.tools"
#: command names the shell itself uses (no tool may take them)
RESERVED = frozenset({"demo", "edit", "info", "help"})
_NAME_RE = re.compile(r"^[a-z][a-z0-9_-]*$")
_REF_RE = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")


@dataclass(frozen=True)
class ToolSpec:
    """What one tool offers the shell, by module path (nothing is imported to declare it).

    Parameters
    ----------
    name : str
        The ``smartshapes <name>`` command, lower-case (``[a-z][a-z0-9_-]*``).
    help : str
        The concept in one line (``smartshapes --help``).
    section : str
        Thesis section, shown as ``(thesis 3.2)`` after ``help`` (empty: none).
    cli : str, optional
        Module with ``register(parser: argparse.ArgumentParser)``.
    demo : str, optional
        Module whose import registers the tool's demo sections.
    demo_order : float
        Where the tool's sections run in ``smartshapes demo`` (after the foundation's).
    editor : str, optional
        Module whose import registers the tool's editor page.
    json_formats : mapping
        ``"format"`` field of a JSON file -> ``"module:function"``, ``function(obj, path) -> dict``.
    extensions : mapping
        Lower-case file extension (``".stf"``) -> ``"module:function"``, ``function(path) -> dict``.
    element_checks : mapping
        Root element type (``"tree"``) -> ``"module:function"``, ``function(root) -> CoherencyChecks``.
    """

    name: str
    help: str
    section: str = ""
    cli: str | None = None
    demo: str | None = None
    demo_order: float = 100.0
    editor: str | None = None
    json_formats: Mapping[str, str] = field(default_factory=dict)
    extensions: Mapping[str, str] = field(default_factory=dict)
    element_checks: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME_RE.match(self.name) or self.name in RESERVED:
            raise ValueError(f"tool name {self.name!r} must match [a-z][a-z0-9_-]* and not be one of {sorted(RESERVED)}")
        if not isinstance(self.help, str) or not self.help.strip() or "\n" in self.help:
            raise ValueError(f"tool {self.name!r}: help must be one non-empty line")
        for what in ("cli", "demo", "editor"):
            mod = getattr(self, what)
            if mod is not None and (not isinstance(mod, str) or not re.match(r"^[A-Za-z_][\w.]*$", mod)):
                raise ValueError(f"tool {self.name!r}: {what} must be a module path, got {mod!r}")
        for what in ("json_formats", "extensions", "element_checks"):
            table = dict(getattr(self, what))
            for key, ref in table.items():
                if not isinstance(ref, str) or not _REF_RE.match(ref):
                    raise ValueError(f"tool {self.name!r}: {what}[{key!r}] must be 'module:function', got {ref!r}")
                if what == "extensions" and (not isinstance(key, str) or not key.startswith(".") or key != key.lower()):
                    raise ValueError(f"tool {self.name!r}: extension {key!r} must be lower-case and start with '.'")
            object.__setattr__(self, what, MappingProxyType(table))

    @property
    def summary(self) -> str:
        """The one-line help of ``smartshapes --help``: the concept and its thesis section."""
        return f"{self.help} (thesis {self.section})" if self.section else self.help


#: the tools of this package, in the order ``smartshapes --help`` lists them (thesis order)
BUILTIN: tuple[ToolSpec, ...] = (
    ToolSpec(
        "parts",
        "swap replaceable substructures between segmented 3D assemblies (shape graphs, matching cuts)",
        "3.2",
        cli="smartshapes.parts.cli",
        demo="smartshapes.demo.parts",
        demo_order=30,
        editor="smartshapes.editor.pages.parts",
        json_formats={"smartshapes.parts.graph": "smartshapes.parts:_describe_graph"},
    ),
    ToolSpec(
        "worldbrush",
        "learn distribution 'colors' (PCF/GCF/MCF) from a 2D world and paint new distributions",
        "3.3",
        cli="smartshapes.worldbrush.cli",
        demo="smartshapes.demo.worldbrush",
        demo_order=10,
        editor="smartshapes.editor.pages.worldbrush",
        json_formats={
            "smartshapes.world": "smartshapes.worldbrush.io:_describe_world",
            "smartshapes.palette": "smartshapes.worldbrush.io:_describe_palette",
        },
    ),
    ToolSpec(
        "grammars",
        "sculpt hierarchical objects whose deformation rules keep them coherent",
        "3.4",
        cli="smartshapes.grammars.cli",
        demo="smartshapes.demo.grammars",
        demo_order=20,
        editor="smartshapes.editor.pages.grammars",
        element_checks={t: "smartshapes.grammars.library:checks_for" for t in ("tree", "house", "forest", "village", "flock", "scene")},
    ),
    ToolSpec(
        "waterfalls",
        "draw river and waterfall networks over a terrain; flows, meshes and carved terrain follow",
        "4.2",
        cli="smartshapes.waterfalls.cli",
        demo="smartshapes.demo.waterfalls",
        demo_order=40,
        editor="smartshapes.editor.pages.waterfalls",
        json_formats={
            "smartshapes.waterfalls.scene": "smartshapes.waterfalls.controllers:_describe_scene",
            "smartshapes.waterfalls.network": "smartshapes.waterfalls.controllers:_describe_network",
        },
    ),
    ToolSpec(
        "fluids",
        "extract space-time features from liquid mesh sequences; copy, edit and paste them",
        "4.3",
        cli="smartshapes.fluids.cli",
        demo="smartshapes.demo.fluids",
        demo_order=50,
        editor="smartshapes.editor.pages.fluids",
        json_formats={"smartshapes.fluids.features": "smartshapes.fluids.extraction:_describe_features"},
        extensions={".stf": "smartshapes.fluids.fileformat:describe_feature_file"},
    ),
)

_BUILTIN_BY_NAME = {t.name: t for t in BUILTIN}
_plugins: tuple[ToolSpec, ...] | None = None


def _load_plugins() -> tuple[ToolSpec, ...]:
    """The :class:`ToolSpec` objects published under :data:`ENTRY_POINT_GROUP` (once per process)."""
    global _plugins
    if _plugins is not None:
        return _plugins
    found: list[ToolSpec] = []
    try:
        from importlib.metadata import entry_points

        eps = list(entry_points(group=ENTRY_POINT_GROUP))
    except Exception as exc:  # broken metadata somewhere on sys.path: the built-in tools still work
        log.warning("smartshapes: could not read the %s entry points (%s); plug-in tools are skipped", ENTRY_POINT_GROUP, type(exc).__name__)
        eps = []
    taken = set(_BUILTIN_BY_NAME)
    for ep in sorted(eps, key=lambda e: e.name):
        try:
            spec = ep.load()
        except Exception as exc:
            log.warning("smartshapes: plug-in tool %r (%s) cannot be loaded: %s: %s", ep.name, ep.value, type(exc).__name__, exc)
            continue
        if callable(spec) and not isinstance(spec, ToolSpec):
            try:
                spec = spec()
            except Exception as exc:
                log.warning("smartshapes: plug-in tool %r (%s) failed to describe itself: %s: %s", ep.name, ep.value, type(exc).__name__, exc)
                continue
        if not isinstance(spec, ToolSpec):
            log.warning(
                "smartshapes: plug-in tool %r (%s) is a %s, not a smartshapes.manifest.ToolSpec; skipped", ep.name, ep.value, type(spec).__name__
            )
            continue
        if spec.name in taken:
            log.warning("smartshapes: plug-in tool %r (%s) takes a name already in use; skipped", spec.name, ep.value)
            continue
        taken.add(spec.name)
        found.append(spec)
    _plugins = tuple(found)
    return _plugins


def builtin() -> tuple[ToolSpec, ...]:
    """The tools of this package (no entry-point look-up)."""
    return BUILTIN


def tools(*, plugins: bool = True) -> tuple[ToolSpec, ...]:
    """Every tool: the built-in ones in thesis order, then the plug-ins by name."""
    return BUILTIN + (_load_plugins() if plugins else ())


def names(*, plugins: bool = True) -> list[str]:
    """The tools' command names, in :func:`tools` order."""
    return [t.name for t in tools(plugins=plugins)]


def get(name: str) -> ToolSpec | None:
    """The tool called ``name`` (built-in first; the entry points are read only for other names)."""
    if name in _BUILTIN_BY_NAME:
        return _BUILTIN_BY_NAME[name]
    if not isinstance(name, str) or not _NAME_RE.match(name) or name in RESERVED:
        return None
    return next((t for t in _load_plugins() if t.name == name), None)


def json_describer(fmt: str) -> str | None:
    """``"module:function"`` describing JSON files of format ``fmt``, or None."""
    for t in tools():
        if fmt in t.json_formats:
            return t.json_formats[fmt]
    return None


def element_checks(root_type: str) -> str | None:
    """``"module:function"`` giving the coherency checks of complex objects of root type ``root_type``, or None."""
    for t in tools():
        if root_type in t.element_checks:
            return t.element_checks[root_type]
    return None


def extension_describers() -> dict[str, str]:
    """Extension -> ``"module:function"`` of every tool's binary-format describers."""
    out: dict[str, str] = {}
    for t in tools():
        for ext, ref in t.extensions.items():
            out.setdefault(ext, ref)
    return out


def is_absent(module: str, exc: ModuleNotFoundError) -> bool:
    """True when ``exc`` says ``module`` itself, or a package above it other than ``smartshapes``, is
    not there (a tool left out of this install), False for a module that one imports (a bug, or a
    missing dependency the CLI reports as such)."""
    parents = {module.rsplit(".", i)[0] for i in range(module.count(".") + 1)}
    return exc.name in parents - {"smartshapes"}


def resolve(ref: str) -> Any:
    """Import ``"module:function"`` and return the function."""
    import importlib

    module, _, attr = ref.partition(":")
    return getattr(importlib.import_module(module), attr)
