"""Writing an assembly of LDraw parts back as an LDraw ``.mpd`` (LeoCAD, LDView, Studio open it).

:func:`assembly_mpd` turns an assembly whose parts are LDraw part instances (their file in
``graph.names``, colour code in ``graph.codes``, placement in ``graph.poses``) into MPD text:

* the substructure tree becomes the MPD's sub-files: every substructure instance is a
  ``0 FILE`` section holding its own parts (placed relative to the substructure's pose) and a
  type-1 reference to each child substructure; the root is the main model. Instances whose
  contents are the same (a sub-model used twice and left alone) share one section. A section
  keeps its sub-model's file name; a changed one gets `` v2``, `` v3`` ... appended;
* parts are written with their own colour codes; sub-model references with colour 16
  (inherit), so the colours read back are the parts' own;
* coordinates go back to LDraw's frame (``-y`` up): a line's matrix is the placement of the
  part (or sub-model) in its parent's frame, ``P_parent^-1 P`` with world poses (the main
  model's pose is :data:`~smartshapes.parts.ldraw.LDRAW_TO_WORLD`), written with 6 decimals.

Reading the file again (:func:`smartshapes.parts.assembly.load_assembly`, with the same library)
gives the same parts in the same places, hence the same shape graph (tested).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from smartshapes.errors import BadInput
from smartshapes.parts.ldraw import LDRAW_TO_WORLD

__all__ = ["assembly_mpd", "save_mpd"]

_L = np.eye(4)
_L[:3, :3] = LDRAW_TO_WORLD  # the world pose of the LDraw frame (the main model's)


def _num(x: float) -> str:
    s = f"{float(x):.6f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _line(code: int, M: np.ndarray, name: str) -> str:
    """A type-1 line placing ``name`` by the LDraw-frame affine ``M`` (4, 4)."""
    t = M[:3, 3]
    R = M[:3, :3]
    vals = [t[0], t[1], t[2], R[0, 0], R[0, 1], R[0, 2], R[1, 0], R[1, 1], R[1, 2], R[2, 0], R[2, 1], R[2, 2]]
    return f"1 {int(code)} " + " ".join(_num(v) for v in vals) + f" {name}"


def _clean_name(name: str) -> str:
    name = re.sub(r"[\r\n]+", " ", str(name)).strip() or "model.ldr"
    return name if re.search(r"\.(ldr|dat|mpd)$", name, re.I) else name + ".ldr"


def assembly_mpd(asm, *, title: str | None = None) -> str:
    """The MPD text of ``asm`` (see the module docstring). BadInput unless every part is an LDraw part."""
    g = asm.graph
    bad = [i for i in range(g.n) if g.codes[i] < 0 or not str(g.names[i]).lower().endswith(".dat")]
    if bad:
        raise BadInput(f"{g.name}: part {g.ids[bad[0]]} ({g.names[bad[0]]}) is not an LDraw part; only LDraw assemblies can be written as .mpd")
    subs = {s["id"]: s for s in g.substructures}
    roots = [s["id"] for s in g.substructures if not s.get("parent")]
    root = roots[0] if roots else None
    children: dict[str | None, list[str]] = {}
    for s in g.substructures:
        if s["id"] != root:
            par = s.get("parent") if s.get("parent") in subs else root
            children.setdefault(par, []).append(s["id"])
    direct: dict[str | None, list[int]] = {}
    for i in range(g.n):
        gid = g.groups[i] if g.groups[i] in subs else root
        direct.setdefault(gid, []).append(i)
    pose = {sid: np.asarray(s.get("pose", np.eye(4)), dtype=np.float64) for sid, s in subs.items()}
    if root is None:
        pose[None] = _L
    # a type-1 line's matrix is the child's LDraw placement in its parent's: with world poses
    # P = L W (W the accumulated LDraw matrix), A = W_parent^-1 W_child = P_parent^-1 P_child
    sections: dict[tuple, str] = {}  # content -> section name
    used: dict[str, int] = {}
    order: list[tuple[str, list[str], str]] = []  # (name, lines, description)

    def emit(sid: str | None) -> str:
        base = np.linalg.inv(pose[sid])
        lines = []
        for c in children.get(sid, []):
            name = emit(c)
            lines.append(_line(16, base @ pose[c], name))
        for i in direct.get(sid, []):
            lines.append(_line(int(g.codes[i]), base @ g.poses[i], str(g.names[i])))
        key = tuple(lines)
        if key in sections:
            return sections[key]
        want = _clean_name(subs[sid].get("name", sid) if sid in subs else (title or g.name))
        name = want
        if name.lower() in used:
            used[name.lower()] += 1
            stem, ext = os.path.splitext(want)
            name = f"{stem} v{used[want.lower()]}{ext}"
        used.setdefault(name.lower(), 1)
        used.setdefault(want.lower(), used.get(want.lower(), 1))
        sections[key] = name
        desc = os.path.splitext(name)[0]
        order.append((name, lines, desc))
        return name

    main = emit(root)
    # the main model first (LDraw reads the first section as the model)
    order.sort(key=lambda x: x[0] != main)
    out = []
    for name, lines, desc in order:
        out += [f"0 FILE {name}", f"0 {desc}", f"0 Name: {name}", "0 Author: smartshapes (parts vary)", "0 !LDRAW_ORG Unofficial_Model", ""]
        out += lines
        out += ["0 NOFILE", ""]
    return "\n".join(out)


def save_mpd(asm, path: str | os.PathLike[str], *, title: str | None = None) -> Path:
    """Write ``asm`` as an ``.mpd`` atomically (see :func:`assembly_mpd`)."""
    from smartshapes.core.io import write_bytes_atomic

    p = Path(path)
    if p.suffix.lower() not in (".mpd", ".ldr"):
        p = p.with_suffix(".mpd")
    text = assembly_mpd(asm, title=title or p.stem)
    return write_bytes_atomic(p, (text + "\n").encode("ascii", errors="replace"))
