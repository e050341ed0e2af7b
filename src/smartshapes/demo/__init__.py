"""``smartshapes demo``: run every tool on generated example data and write a browsable gallery.

The demo is a registry of *sections*, one per tool. A section is a function
``fn(out_dir: Path, seed: int) -> list[DemoItem]`` that writes its results (PNG previews, meshes,
JSON) into ``out_dir`` (its own sub-folder, ``<demo folder>/<section name>/``) and describes
each file with a :class:`DemoItem`. :func:`run_demo` runs the sections in registration order and
writes, at the top of the demo folder:

* ``index.html``: a self-contained gallery (inline CSS, images by relative ``<img>``, links to
  meshes and JSON, captions with figures such as vertex counts and coherency measurements);
* ``demo.json``: the same content, machine readable. It holds no timings or absolute paths, so
  the same seed gives a byte-identical ``demo.json`` (as it does for every JSON/NPY output).

A tool adds itself to the demo with :func:`register_section` in the module its
:class:`~smartshapes.manifest.ToolSpec` names as ``demo`` (:mod:`smartshapes.manifest`): :func:`run_demo`
imports the ones that exist, in the tools' ``demo_order``, and importing one registers its sections.
The built-in tools' sections are the submodules of this package (``smartshapes.demo.parts``,
``.worldbrush``, ``.grammars``, ``.waterfalls``, ``.fluids``): they run a tool on example data
(:mod:`smartshapes.examples`), which sits above the tools, so they belong to the demo layer and
not to the tools. The sections of the foundation, defined here, are ``terrain``
(:func:`smartshapes.examples.terrain.fbm_terrain`) and ``tree``
(:func:`smartshapes.objects.tree.lsystem_tree`, thesis 3.1.1.2).
"""

from __future__ import annotations

import html
import importlib
import json
import os
import re
import time
import traceback
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from smartshapes import manifest
from smartshapes.errors import BadInput, SmartShapesError

__all__ = ["DemoItem", "DemoSection", "register_section", "available_sections", "run_demo"]

DEMO_FORMAT = "smartshapes.demo"
DEMO_FORMAT_VERSION = 1
#: tools whose demo module (:attr:`smartshapes.manifest.ToolSpec.demo`), when present, registers demo
#: sections, in this order (read from the manifest; plug-in tools come in when the demo runs)
TOOL_PACKAGES: tuple[str, ...] = tuple(t.name for t in sorted(manifest.builtin(), key=lambda t: t.demo_order) if t.demo)
_NAME_RE = re.compile(r"^[a-z][a-z0-9_-]*$")
_IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".gif", ".svg", ".webp"}


@dataclass(frozen=True)
class DemoItem:
    """One result file of a demo section.

    Parameters
    ----------
    title : str
        Short title shown above the file in the gallery.
    path : path
        The file the section wrote, inside the section's folder (absolute, or relative to the
        section's folder).
    caption : str
        One or two sentences shown under the file: what it is, with its key figures.
    figures : mapping, optional
        Machine-readable figures (numbers, strings, lists) written into ``demo.json`` and listed
        under the caption, e.g. ``{"vertices": 2662, "branch.children_attached_m": 0.0}``.
    """

    title: str
    path: str | os.PathLike[str]
    caption: str = ""
    figures: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class DemoSection:
    """A registered demo section: ``fn(out_dir, seed) -> list[DemoItem]``."""

    name: str
    title: str
    fn: Callable[[Path, int], list[DemoItem]]


_SECTIONS: dict[str, DemoSection] = {}


def register_section(name: str, title: str, fn: Callable[[Path, int], list[DemoItem]]) -> DemoSection:
    """Add (or replace, keeping its place) the demo section ``name``.

    Parameters
    ----------
    name : str
        Folder-safe identifier (``[a-z][a-z0-9_-]*``), also the section's sub-folder.
    title : str
        Heading in the gallery.
    fn : callable
        ``fn(out_dir: Path, seed: int) -> list[DemoItem]``; writes into ``out_dir`` (created
        beforehand) and must be deterministic in ``seed``.
    """
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise BadInput(f"demo section name {name!r} must match [a-z][a-z0-9_-]* (it names a folder)")
    if not callable(fn):
        raise BadInput(f"demo section {name!r}: fn must be callable(out_dir, seed), got {type(fn).__name__}")
    section = DemoSection(name, str(title), fn)
    _SECTIONS[name] = section
    return section


def _load_section_modules() -> None:
    for tool in sorted(manifest.tools(), key=lambda t: t.demo_order):  # stable: ties keep the manifest's order
        name = tool.demo
        if name is None:
            continue
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if not manifest.is_absent(name, exc):
                raise


def available_sections() -> list[str]:
    """Names of the registered sections, in the order :func:`run_demo` runs them."""
    _load_section_modules()
    return list(_SECTIONS)


# --- helpers shared by sections ---------------------------------------------------------
def _save_bytes(path: Path, data: bytes) -> Path:
    from smartshapes.core.io import write_bytes_atomic

    return write_bytes_atomic(path, data)


def _plain(value: Any) -> Any:
    """JSON-ready copy of a figure value (numpy scalars and arrays become numbers and lists)."""
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return str(value)  # JSON has no inf / nan
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return str(value)


# --- built-in sections --------------------------------------------------------------------
def _terrain_section(out_dir: Path, seed: int) -> list[DemoItem]:
    from smartshapes.core.io import save_heightmap, save_mesh
    from smartshapes.examples.terrain import fbm_terrain, terrain_preview_png, valley_mask

    hm = fbm_terrain(seed=seed)
    rows, cols = hm.shape
    st = hm.stats()
    mask = valley_mask(hm)
    valley_mean, rest_mean = float(hm.z[mask].mean()), float(hm.z[~mask].mean())
    npy = save_heightmap(hm, out_dir / "terrain.npy")
    asc = save_heightmap(hm, out_dir / "terrain.asc")
    png = terrain_preview_png(hm, out_dir / "terrain.png")
    V, F = hm.to_mesh()
    ply = save_mesh((V, F), out_dir / "terrain.ply")
    grid = {"rows": rows, "cols": cols, "cell_size_m": hm.cell_size[0], "min_m": st["min"], "max_m": st["max"]}
    return [
        DemoItem(
            "Shaded relief",
            png,
            f"fBm + ridged noise terrain, seed {seed}: {rows} x {cols} cells of {hm.cell_size[0]:g} m, "
            f"relief {st['max'] - st['min']:.1f} m. The carved valley (green, draining south) averages "
            f"{valley_mean:.1f} m against {rest_mean:.1f} m elsewhere.",
            {**grid, "valley_mean_m": valley_mean, "rest_mean_m": rest_mean},
        ),
        DemoItem(
            "Terrain mesh (PLY)",
            ply,
            f"Cell centres triangulated: {len(V)} vertices, {len(F)} triangles, z up.",
            {"vertices": len(V), "faces": len(F)},
        ),
        DemoItem("Heights (NPY)", npy, f"Elevation array ({rows}, {cols}) in metres, row 0 north, column 0 west.", grid),
        DemoItem(
            "Heights (ESRI ASCII grid)", asc, f"The same grid with its georeferencing: origin {hm.origin}, cell size {hm.cell_size[0]:g} m.", grid
        ),
    ]


def _tree_section(out_dir: Path, seed: int) -> list[DemoItem]:
    from smartshapes.core.element import Element
    from smartshapes.core.io import save_mesh
    from smartshapes.objects.tree import TREE_CHECKS, lsystem_tree, tree_mesh, tree_preview_png

    depth, sides = 4, 10
    tree = lsystem_tree(seed=seed, depth=depth)
    branches = tree.of_type("branch")
    json_path = _save_bytes(out_dir / "tree.json", tree.to_json().encode("utf-8"))
    mesh = tree_mesh(tree, sides=sides)
    obj = save_mesh(mesh, out_dir / "tree.obj")
    png = tree_preview_png(tree, out_dir / "tree.png")

    worst = TREE_CHECKS.measure(tree)
    violations = TREE_CHECKS.violations(tree)
    # a naive edit (Fig. 3.4b): move one sub-branch away from its parent's end; the check measures it
    broken = Element.from_json(tree.to_json(), where="tree.json")
    moved = broken.of_type("branch")[1]
    shift = np.array([0.3, 0.0, 0.4])  # 0.5 m
    for key in ("start", "end"):
        moved.params[key] = moved.params[key] + shift
    broken_v = [v for v in TREE_CHECKS.violations(broken) if v.check == "branch.children_attached"]
    detected = max((v.magnitude for v in broken_v), default=0.0)
    report = {
        "checks": TREE_CHECKS.describe(),
        "worst": worst,
        "violations": [str(v) for v in violations],
        "naive_edit": {"moved_branch": moved.id, "displacement_m": float(np.linalg.norm(shift)), "violations": [str(v) for v in broken_v]},
    }
    report_path = _save_bytes(out_dir / "tree_coherency.json", json.dumps(_plain(report), indent=1).encode("utf-8"))
    counts = {"branches": len(branches), "depth": depth, "vertices": len(mesh.vertices), "faces": len(mesh.faces)}
    return [
        DemoItem(
            "L-system tree",
            png,
            f"Stochastic bracketed L-system, seed {seed}, depth {depth}: {len(branches)} branches as a complex object "
            f"(thesis Fig. 3.3). Coherency: {len(violations)} violations; worst sub-branch gap "
            f"{worst.get('branch.children_attached', 0.0):.3g} m.",
            {**counts, **{f"{k}_m": v for k, v in worst.items()}, "violations": len(violations)},
        ),
        DemoItem(
            "Tree mesh (OBJ)",
            obj,
            f"One capped {sides}-sided cylinder per branch: {len(mesh.vertices)} vertices, {len(mesh.faces)} triangles.",
            counts,
        ),
        DemoItem(
            "Complex object (JSON)",
            json_path,
            f"The element hierarchy (Element.to_json): 1 tree, {len(branches)} branches with start, end, radius.",
            {"elements": len(tree)},
        ),
        DemoItem(
            "Coherency report (JSON)",
            report_path,
            f"TREE_CHECKS on the tree, and on a naive edit moving branch {moved.id} by {np.linalg.norm(shift):.2g} m: "
            f"branch.children_attached measures {detected:.3g} m.",
            {"naive_edit_displacement_m": float(np.linalg.norm(shift)), "naive_edit_detected_m": detected},
        ),
    ]


register_section("terrain", "Procedural terrain (fBm + ridged noise, carved valley)", _terrain_section)
register_section("tree", "Procedural tree: a complex object and its coherency (thesis 3.1)", _tree_section)


# --- running --------------------------------------------------------------------------------
def _item_record(item: Any, section: DemoSection, sec_dir: Path, out: Path) -> dict[str, Any]:
    if not isinstance(item, DemoItem):
        raise BadInput(f"demo section {section.name!r} returned a {type(item).__name__}; it must return DemoItem objects")
    p = Path(item.path)
    if not p.is_absolute():
        p = sec_dir / p
    p = p.resolve()
    try:
        rel = p.relative_to(out.resolve())
    except ValueError:
        raise BadInput(f"demo section {section.name!r}: {p} is outside the demo folder {out}; write into the out_dir it is given") from None
    if not p.is_file():
        raise BadInput(f"demo section {section.name!r} lists {rel.as_posix()}, which it did not write")
    return {"title": str(item.title), "path": rel.as_posix(), "caption": str(item.caption), "figures": _plain(dict(item.figures))}


def run_demo(
    out_dir: str | os.PathLike[str] = "smartshapes-demo",
    *,
    seed: int = 0,
    progress: bool = True,
    sections: Iterable[str] | None = None,
) -> Path:
    """Run the demo sections, write their results, ``index.html`` and ``demo.json``; return the index path.

    Parameters
    ----------
    out_dir : path
        Demo folder (created if needed); each section writes into ``out_dir/<name>/``.
    seed : int
        Seed handed to every section; the same seed gives byte-identical JSON/NPY outputs.
    progress : bool
        Show a progress bar over the sections (stderr).
    sections : iterable of str, optional
        Run only these sections (default: all, see :func:`available_sections`).

    Returns
    -------
    Path
        ``out_dir/index.html``.

    Raises
    ------
    SmartShapesError
        After writing the gallery, if any section failed (the others' results are kept; the
        gallery and ``demo.json`` show each failure).
    """
    from smartshapes import __version__
    from smartshapes.core.progress import progress as progress_bar

    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise BadInput(f"demo seed must be a non-negative integer, got {seed!r}")
    seed = int(seed)
    # absolute, so that sections may return item paths relative to the working directory or not
    out = Path(out_dir).resolve()
    if out.exists() and not out.is_dir():
        raise BadInput(f"{out}: the demo output must be a folder, but a file has this name; pass another --out")
    out.mkdir(parents=True, exist_ok=True)
    names = available_sections()
    if sections is not None:
        wanted = list(sections)
        unknown = [n for n in wanted if n not in _SECTIONS]
        if unknown:
            raise BadInput(f"unknown demo section(s) {', '.join(unknown)}; available: {', '.join(names)}")
        names = [n for n in names if n in wanted]

    records: list[dict[str, Any]] = []
    timings: dict[str, float] = {}
    tracebacks: dict[str, str] = {}
    first_error: BaseException | None = None
    for name in progress_bar(names, desc="smartshapes demo", enabled=progress, unit="section"):
        section = _SECTIONS[name]
        sec_dir = out / name
        sec_dir.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        record: dict[str, Any] = {"name": name, "title": section.title}
        try:
            items = section.fn(sec_dir, seed)
            if items is None or isinstance(items, (str, bytes, DemoItem)):
                raise BadInput(f"demo section {name!r} must return a list of DemoItem, got {type(items).__name__}")
            record["items"] = [_item_record(it, section, sec_dir, out) for it in items]
            record["status"] = "ok"
        except Exception as exc:  # recorded in the gallery and re-raised below, never ignored
            record["status"] = "failed"
            record["items"] = []
            record["error"] = f"{type(exc).__name__}: {exc}"
            tracebacks[name] = traceback.format_exc()
            first_error = first_error or exc
        timings[name] = time.perf_counter() - t0
        records.append(record)

    summary = {
        "format": DEMO_FORMAT,
        "version": DEMO_FORMAT_VERSION,
        "smartshapes": __version__,
        "seed": seed,
        "index": "index.html",
        "sections": records,
    }
    _save_bytes(out / "demo.json", (json.dumps(summary, indent=1) + "\n").encode("utf-8"))
    index = _save_bytes(out / "index.html", _render_html(summary, timings, tracebacks, out).encode("utf-8"))
    failed = [r for r in records if r["status"] == "failed"]
    if failed:
        listing = "; ".join(f"{r['name']}: {r['error']}" for r in failed)
        raise SmartShapesError(
            f"demo: {len(failed)} of {len(records)} section(s) failed ({listing}); the other results are in {index}"
        ) from first_error
    return index


# --- the gallery ------------------------------------------------------------------------------
_CSS = """
body{font:15px/1.45 system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0;background:#f4f5f7;color:#1d2327}
header{background:#20303c;color:#fff;padding:18px 28px}header h1{margin:0;font-size:22px}
header p{margin:4px 0 0;opacity:.8}main{padding:8px 28px 40px}
section{margin-top:26px}h2{font-size:18px;margin:0 0 10px;border-bottom:1px solid #d5d9de;padding-bottom:4px}
.grid{display:grid;align-items:start;grid-template-columns:repeat(auto-fill,minmax(300px,1fr));gap:16px}
.card{background:#fff;border-radius:8px;box-shadow:0 1px 3px rgba(0,0,0,.12);padding:12px}
.card h3{font-size:15px;margin:0 0 8px}.card img{width:100%;height:auto;border-radius:4px;background:#eef}
.card p{margin:8px 0 4px}.file{display:inline-block;padding:6px 10px;background:#e8eef5;border-radius:4px;text-decoration:none}
dl{display:grid;grid-template-columns:auto 1fr;gap:0 10px;font-size:12.5px;color:#50575e;margin:6px 0 0}
dt{font-family:ui-monospace,monospace}dd{margin:0}.time{font-size:12px;color:#7a8288;font-weight:normal}
.error{background:#fde8e8;border:1px solid #f5a3a3;border-radius:6px;padding:10px;color:#8a1f11}
pre{white-space:pre-wrap;font-size:12px}
"""


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list):
        return ", ".join(_fmt(v) for v in value)
    return str(value)


def _human_size(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1024 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} B"


def _render_html(summary: dict[str, Any], timings: Mapping[str, float], tracebacks: Mapping[str, str], out: Path) -> str:
    esc = html.escape
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>smartshapes demo (seed {summary['seed']})</title><style>{_CSS}</style></head><body>",
        f"<header><h1>smartshapes demo</h1><p>smartshapes {esc(summary['smartshapes'])}, seed {summary['seed']}: "
        "every tool run on example data generated by the package. Machine-readable summary: "
        '<a style="color:#9fd3ff" href="demo.json">demo.json</a>.</p></header><main>',
    ]
    for sec in summary["sections"]:
        t = timings.get(sec["name"])
        took = f' <span class="time">{t:.2f} s</span>' if t is not None else ""
        parts.append(f'<section id="{esc(sec["name"])}"><h2>{esc(sec["title"])}{took}</h2>')
        if sec["status"] == "failed":
            tb = tracebacks.get(sec["name"], "")
            parts.append(
                f'<div class="error"><strong>This section failed.</strong> {esc(sec["error"])}<details><summary>traceback</summary><pre>{esc(tb)}</pre></details></div>'
            )
        parts.append('<div class="grid">')
        for item in sec["items"]:
            href = esc(item["path"], quote=True)
            if Path(item["path"]).suffix.lower() in _IMAGE_SUFFIXES:
                body = f'<a href="{href}"><img src="{href}" alt="{esc(item["title"], quote=True)}" loading="lazy"></a>'
            else:
                size = (out / item["path"]).stat().st_size
                body = f'<a class="file" href="{href}">{esc(Path(item["path"]).name)}</a> <span class="time">{_human_size(size)}</span>'
            figs = "".join(f"<dt>{esc(str(k))}</dt><dd>{esc(_fmt(v))}</dd>" for k, v in item["figures"].items())
            parts.append(
                f'<div class="card"><h3>{esc(item["title"])}</h3>{body}<p>{esc(item["caption"])}</p>'
                + (f"<dl>{figs}</dl>" if figs else "")
                + "</div>"
            )
        parts.append("</div></section>")
    parts.append("</main></body></html>")
    return "\n".join(parts) + "\n"
