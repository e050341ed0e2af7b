"""``smartshapes fluids <verb>``: space-time features of liquid mesh sequences (thesis 4.3).

SEQ is a folder of numbered frames (``frame_0000.npz``, ``mesh_0001.obj`` ...) or one ``.npz``;
OUT_SEQ/ gets the same names, numbering and format. Each verb parses its arguments, calls the
fluids API once and prints a one-line summary; inputs are never modified.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from smartshapes.errors import BadInput
from smartshapes import cli_types as ct

__all__ = ["register"]


def _vec3(text: str, what: str) -> tuple[float, float, float]:
    try:
        parts = [float(x) for x in text.split(",")]
    except ValueError:
        parts = []
    if len(parts) != 3:
        raise BadInput(f"{what}: expected three numbers X,Y,Z, got {text!r}")
    return tuple(parts)  # type: ignore[return-value]


def _at(text: str, what: str) -> tuple[tuple[float, float, float], int]:
    """``X,Y,Z@T`` -> ((x, y, z), t)."""
    point, sep, frame = str(text).partition("@")
    try:
        t = int(frame)
    except ValueError:
        t = -1
    if not sep or t < 0:
        raise BadInput(f"{what}: expected X,Y,Z@T (a point and a 0-based frame), got {text!r}")
    return _vec3(point, what), t


def _detection_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("detection (thesis 4.3.3.2) and aggregation (4.3.3.4)")
    g.add_argument("--beta", type=ct.integer(0, 1000), default=10, help="diffusion iterations of the curvature, Eq. 4.19 (default 10)")
    g.add_argument("--gamma", type=ct.finite(-1e9, 1e9), default=8.0, help="curvature threshold in 1/length units, Eq. 4.20 (default 8)")
    g.add_argument(
        "--curvature",
        choices=("convex", "thesis", "magnitude"),
        default="convex",
        help="sign: convex = 2H, positive on crests (default); thesis = norm.Δpos; magnitude = |2H|",
    )
    m = g.add_mutually_exclusive_group()
    m.add_argument("--close", type=ct.integer(0, 1000), metavar="K", help="closure of order K after the threshold (default 3)")
    m.add_argument("--open", type=ct.integer(0, 1000), metavar="K", help="opening of order K after the threshold instead of the closure")
    m.add_argument("--no-morphology", action="store_true", help="no erosion/dilation after the threshold")
    g.add_argument("--min-vertices", type=ct.count(10**9), default=20, help="drop frame features with fewer vertices (default 20)")
    t = g.add_mutually_exclusive_group()
    t.add_argument(
        "--threshold",
        type=ct.nonnegative(1e9),
        default=None,
        metavar="E",
        help="aggregation threshold: edges costing more than E (Eq. 4.22) are dropped (default 0.01)",
    )
    t.add_argument(
        "--thesis-threshold",
        action="store_true",
        help="the thesis's threshold read literally, E = 0.3 x L(M) (L the bounding-box diagonal; fewer, longer features)",
    )
    g.add_argument(
        "--paint-in",
        action="append",
        default=[],
        metavar="X,Y,Z@T",
        help="paint the vertices within --brush of X,Y,Z at frame T into the region of interest (repeatable)",
    )
    g.add_argument(
        "--paint-out",
        action="append",
        default=[],
        metavar="X,Y,Z@T",
        help="paint them out of it (repeatable; strokes apply in the order given, ins first)",
    )
    g.add_argument("--brush", type=ct.positive(hi=1e9), default=0.02, metavar="R", help="paint radius, length units (default 0.02)")
    g.add_argument("--split-merges", action="store_true", help="end a feature when a closed part (a drop) joins an open one")
    g.add_argument("--workers", type=ct.workers(), default=None, help="processes for the per-frame work (default: CPU count)")
    g.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        default=None,
        help="per-frame work on Dask: tcp://HOST:PORT, a scheduler JSON file, or 'local' (--workers processes)",
    )


def _params(args):
    from smartshapes.fluids.detection import DetectionParams

    if args.no_morphology:
        morph: tuple = ()
    elif args.open is not None:
        morph = (("open", args.open),)
    else:
        morph = (("close", 3 if args.close is None else args.close),)
    return DetectionParams(beta=args.beta, gamma=args.gamma, morphology=morph, curvature=args.curvature, min_vertices=args.min_vertices)


def _paint(args, seq):
    from smartshapes.fluids.extraction import paint_strokes

    strokes = [(t, p, args.brush, True) for p, t in (_at(x, "--paint-in") for x in args.paint_in)]
    strokes += [(t, p, args.brush, False) for p, t in (_at(x, "--paint-out") for x in args.paint_out)]
    return paint_strokes(seq, strokes) if strokes else None


def _extract(args, seq):
    from smartshapes.fluids.aggregation import DEFAULT_EPSILON
    from smartshapes.fluids.extraction import extract_features

    eps = "thesis" if args.thesis_threshold else (DEFAULT_EPSILON if args.threshold is None else args.threshold)
    paint = _paint(args, seq)
    if args.scheduler is not None:  # the same extraction, per-frame work on a Dask cluster (smartshapes.distributed)
        from smartshapes.distributed import get_executor

        with get_executor(args.scheduler, args.workers) as executor:
            return extract_features(
                seq, _params(args), epsilon=eps, paint=paint, link_closed_open=not args.split_merges, executor=executor, show_progress=True
            )
    return extract_features(
        seq, _params(args), epsilon=eps, paint=paint, link_closed_open=not args.split_merges, workers=args.workers, show_progress=True
    )


def _which(args, seq, fs) -> list[int]:
    """The selected feature ids: ``--feature 2,3,7``, or the features under each ``--pick`` at ``--frame``."""
    from smartshapes.fluids.groups import feature_ids, parse_feature_ids

    if args.feature is not None:
        return feature_ids(fs, parse_feature_ids(args.feature))
    if not args.pick or args.frame is None:
        raise BadInput("choose the feature(s) with --feature ID[,ID...], or with --pick X,Y,Z [--pick ...] --frame T")
    from smartshapes.fluids.extraction import load_frame

    t = fs._frame_index(args.frame)
    V = load_frame(seq, t).vertices
    ids: list[int] = []
    for text in args.pick:
        fid = fs.select(_vec3(text, "--pick"), t, V)
        if fid not in ids:
            ids.append(fid)
    return ids


def _selection(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--feature",
        metavar="IDS",
        help="id(s) of the space-time feature(s), e.g. 3 or 2,3,7 or 4-9 (see 'features'); several make a feature group, handled as one",
    )
    p.add_argument(
        "--pick",
        action="append",
        default=[],
        type=ct.vector_text(3),
        metavar="X,Y,Z",
        help="select the feature under this point (repeatable: a group) ...",
    )
    p.add_argument("--frame", type=ct.integer(0, 10**7), metavar="T", help="... at this frame (0-based)")


def _out_folder(args, src) -> Path:
    out = Path(args.output)
    if Path(src).resolve() == out.resolve():
        raise BadInput(f"-o {out} is the input sequence; the input is never modified, choose another folder")
    return out


# --- verbs ---------------------------------------------------------------------------------------
def _cmd_features(args) -> int:
    from smartshapes.fluids.extraction import open_sequence

    seq = open_sequence(args.seq)
    fs = _extract(args, seq)
    fs.save(args.output)
    spans = sorted((len(f) for f in fs.features), reverse=True)[:5]
    print(
        f"features: {len(fs.features)} space-time features from {sum(len(f) for f in fs.frame_features)} frame features "
        f"in {fs.n_frames} frames (longest: {', '.join(map(str, spans))} frames) written to {args.output}"
    )
    return 0


def _cmd_copy(args) -> int:
    from smartshapes.fluids.extraction import open_sequence
    from smartshapes.fluids.fileformat import save_feature
    from smartshapes.fluids.groups import FeatureGroup
    from smartshapes.fluids.tools import copy_features

    out = Path(args.output)
    if out.suffix.lower() != ".stf":
        raise BadInput(f"-o {out}: a feature file ends in .stf")
    seq = open_sequence(args.seq)
    fs = _extract(args, seq)
    ids = _which(args, seq, fs)
    rep = copy_features(seq, fs, ids, margin=args.margin, texture_size=args.texture_size)
    what = f"group of {len(ids)} features {','.join(map(str, ids))}" if isinstance(rep, FeatureGroup) else f"feature {ids[0]}"
    print(
        f"copy: {what} (frames {rep.first_frame}..{rep.last_frame if isinstance(rep, FeatureGroup) else rep.frames[-1].frame}, "
        f"{rep.kinds.count('m')} mesh and {rep.kinds.count('t')} texture frames, largest displacement {rep.max_displacements().max():.4g}) "
        f"saved to {save_feature(rep, out)}"
    )
    return 0


def _cmd_cut(args) -> int:
    from smartshapes.fluids.extraction import open_sequence
    from smartshapes.fluids.tools import CutReport, cut_frames, write_frames_like

    seq = open_sequence(args.seq)
    out = _out_folder(args, seq.source)
    fs = _extract(args, seq)
    ids = _which(args, seq, fs)
    rep = CutReport()
    write_frames_like(seq, cut_frames(seq, fs, ids, margin=args.margin, report=rep), out, overwrite=args.overwrite)
    what = f"features {','.join(map(str, ids))}" if len(ids) > 1 else f"feature {ids[0]}"
    print(
        f"cut: {what} removed from frames {rep.frames[0]}..{rep.frames[-1]} ({sum(rep.smoothed)} vertices smoothed, "
        f"{sum(rep.deleted)} deleted, up to {max(rep.max_removed):.4g} removed); {len(seq)} frames written to {out}"
    )
    return 0


def _cmd_paste(args) -> int:
    from smartshapes.fluids.extraction import open_sequence
    from smartshapes.fluids.fileformat import load_feature
    from smartshapes.fluids.groups import FeatureGroup, parse_feature_ids
    from smartshapes.fluids.tools import PasteReport, SpaceTimeTransform, paste_frames, write_frames_like

    path = tuple((t, p) for p, t in (_at(x, "--path") for x in args.path))
    tr = SpaceTimeTransform(
        _vec3(args.at, "--at"),
        rotation=_vec3(args.rotate, "--rotate"),
        scale=args.scale,
        start_frame=args.frame,
        time_scale=args.time_scale,
        fade_in=args.fade_in,
        fade_out=args.fade_out,
        align=not args.keep_orientation,
        path=path,
        path_features=tuple(parse_feature_ids(args.path_features)) if args.path_features else None,
        path_relative=args.path_relative,
    )
    seq = open_sequence(args.target)
    out = _out_folder(args, seq.source)
    rep = load_feature(args.feature_file)
    if not path and not isinstance(rep, FeatureGroup):  # a trajectory or a group: the report check below decides
        _check_lands(seq, rep, tr, args.at)
    report = PasteReport()

    def landed(frames):  # raised before the new sequence is swapped in: OUT_SEQ stays as it was
        yield from frames
        if not any(e["moved"] or e["added"] for e in report.entries):
            raise BadInput(
                f"paste: nothing lands at --at {args.at}: the feature touches no vertex of {seq.source} in frames "
                f"{tr.start_frame}.. (is the point on or near the liquid surface?)"
            )

    write_frames_like(seq, landed(paste_frames(seq, [(rep, tr)], report=report, refine=not args.no_refine)), out, overwrite=args.overwrite)
    touched = sorted({e["target_frame"] for e in report.entries})
    what = f"group of {len(rep.members)} features" if isinstance(rep, FeatureGroup) else "feature"
    moved = f", trajectory through {len(path)} key(s)" if path else ""
    print(
        f"paste: {len(rep)}-frame {what} pasted at {tr.position} into frames {touched[0]}..{touched[-1]} "
        f"(time scale {tr.time_scale:g}, fade in {tr.fade_in}, fade out {tr.fade_out}{moved}); {len(seq)} frames written to {out}"
    )
    return 0


def _check_lands(seq, rep, tr, at_text: str) -> None:
    """BadInput when --at is farther from the target surface than the whole feature reaches.

    The reach is the feature's largest drift (its ``offsets``) plus its largest frame (a texture's
    half diagonal, a mesh frame's box diagonal), times ``--scale``: a paste point farther than that
    from every vertex of the target at the start frame cannot touch the animation.
    """
    import numpy as np

    from smartshapes.fluids.extraction import load_frame

    if not 0 <= tr.start_frame < len(seq):
        return  # paste_frames reports a start frame past the end
    V = np.asarray(load_frame(seq, tr.start_frame).vertices, dtype=np.float64)
    d = float(np.sqrt(np.min(np.einsum("ij,ij->i", V - np.asarray(tr.position), V - np.asarray(tr.position)))))
    sizes = [f.half_size * np.sqrt(2.0) if f.kind == "texture" else float(np.linalg.norm(np.ptp(f.vertices, axis=0))) for f in rep.frames]
    drift = float(np.max(np.linalg.norm(np.asarray(rep.offsets), axis=1))) if len(rep.offsets) else 0.0
    reach = tr.scale * (drift + max(sizes, default=0.0))
    if not d <= 1.5 * reach + 1e-9 * (1.0 + float(np.abs(np.asarray(tr.position)).max())):
        raise BadInput(
            f"paste: nothing lands at --at {at_text}: the target surface at frame {tr.start_frame} is {d:.4g} away, "
            f"the feature reaches {reach:.4g}; choose a point on or near the liquid surface"
        )


def _frames(spec: str | None, n: int) -> list[int]:
    if not spec:
        step = max(1, n // 12)
        return list(range(0, n, step))[:12]
    try:
        parts = [int(x) if x.strip() else None for x in spec.split(":")]
    except ValueError:
        raise BadInput(f"--frames: expected A:B or A:B:STEP (Python slice, 0-based), got {spec!r}") from None
    if len(parts) == 1:
        parts = [parts[0], parts[0] + 1 if parts[0] is not None else None]
    if len(parts) > 3:
        raise BadInput(f"--frames: expected A:B or A:B:STEP, got {spec!r}")
    idx = list(range(n))[slice(*parts)]
    if not idx:
        raise BadInput(f"--frames {spec}: selects no frame of the {n}")
    if len(idx) > 64:
        raise BadInput(f"--frames {spec}: {len(idx)} frames; a contact sheet holds at most 64 (use a STEP)")
    return idx


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise BadInput(f"--size: expected WxH in pixels, got {text!r}") from None
    return w, h


def _cmd_render(args) -> int:
    from smartshapes.fluids.extraction import load_features, open_sequence
    from smartshapes.fluids.render import render_sequence, save_png

    if Path(args.output).suffix.lower() != ".png":
        raise BadInput(f"-o {args.output}: the render is a .png")
    seq = open_sequence(args.seq)
    fs = load_features(args.features, seq, show_progress=True) if args.features else None
    frames = _frames(args.frames, len(seq))
    img = render_sequence(seq, frames, features=fs, size=_size(args.size), columns=args.columns, color_by=args.color)
    save_png(img, args.output)
    print(f"render: {len(frames)} frames ({frames[0]}..{frames[-1]}) as a {img.shape[1]}x{img.shape[0]} contact sheet in {args.output}")
    return 0


def _cmd_temporality(args) -> int:
    from smartshapes.fluids.temporality import temporality

    r = temporality(args.seq, workers=args.workers, show_progress=True)
    if args.json:
        print(json.dumps(r.to_dict()))
    else:
        extra = f", period {r.period} frames" if r.period else ""
        print(
            f"temporality: {r.kind} (confidence {r.confidence:.2f}{extra}; recurrence {r.recurrence:.2f}, drift {r.trend:.2f}, change {r.change:.2f} in {r.changing or '-'})"
        )
    return 0


def register(parser: argparse.ArgumentParser) -> None:
    """Add the fluids verbs to the ``smartshapes fluids`` sub-parser."""
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    fmt = parser.formatter_class

    p = sub.add_parser("features", help="detect, segment and aggregate space-time features (thesis 4.3.3) into FEATURES.json", formatter_class=fmt)
    p.add_argument("seq", type=Path, help="the liquid sequence: folder of numbered frames or one .npz")
    _detection_options(p)
    p.add_argument("-o", "--output", type=Path, required=True, help="FEATURES.json to write")
    p.set_defaults(func=_cmd_features)

    p = sub.add_parser(
        "copy", help="copy a space-time feature into a feature file (.stf: meshes and displacement textures, 4.3.4)", formatter_class=fmt
    )
    p.add_argument("seq", type=Path)
    _selection(p)
    _detection_options(p)
    p.add_argument("--margin", type=ct.integer(0, 100), default=2, help="rings around each frame feature stored with it (default 2)")
    p.add_argument("--texture-size", type=ct.integer(2, 1024), default=None, help="texture resolution (default: from the patch size, 16..128)")
    p.add_argument("-o", "--output", type=Path, required=True, help="FEATURE.stf to write")
    p.set_defaults(func=_cmd_copy)

    p = sub.add_parser("cut", help="remove a space-time feature: its surface is smoothed away, its droplets deleted", formatter_class=fmt)
    p.add_argument("seq", type=Path)
    _selection(p)
    _detection_options(p)
    p.add_argument("--margin", type=ct.integer(0, 100), default=2, help="rings around each frame feature smoothed too (default 2)")
    p.add_argument("--overwrite", action="store_true", help="replace frames already in OUT_SEQ")
    p.add_argument("-o", "--output", type=Path, required=True, help="OUT_SEQ/ folder")
    p.set_defaults(func=_cmd_cut)

    p = sub.add_parser("paste", help="paste a feature file into a sequence with a space-time transform and fades (4.3.5)", formatter_class=fmt)
    p.add_argument("target", type=Path, help="TARGET_SEQ")
    p.add_argument("feature_file", type=Path, help="FEATURE.stf (from 'copy')")
    p.add_argument("--at", required=True, type=ct.vector_text(3), metavar="X,Y,Z", help="target point where the feature lands")
    p.add_argument("--frame", type=ct.integer(0, 10**7), required=True, metavar="T", help="target frame of the feature's first frame")
    p.add_argument(
        "--rotate",
        default="0,0,0",
        type=ct.vector_text(3, bound=1e6, names="RX,RY,RZ"),
        metavar="RX,RY,RZ",
        help="rotation in degrees about the world axes (default 0,0,0)",
    )
    p.add_argument("--scale", type=ct.finite(1e-6, 1e6, lo_open=False), default=1.0, help="spatial scale (default 1)")
    p.add_argument("--time-scale", type=ct.finite(1e-3, 1e3), default=1.0, help="> 1 slows the feature down, < 1 speeds it up (default 1)")
    p.add_argument("--fade-in", type=ct.integer(0, 10**6), default=0, metavar="N", help="frames over which it grows in (default 0)")
    p.add_argument("--fade-out", type=ct.integer(0, 10**6), default=0, metavar="N", help="frames over which it fades out (default 0)")
    p.add_argument("--keep-orientation", action="store_true", help="do not align the feature with the target surface's normal")
    p.add_argument(
        "--path",
        action="append",
        default=[],
        metavar="X,Y,Z@T",
        help="trajectory editing: at target frame T the feature's centre passes through X,Y,Z (repeatable; the offset is "
        "interpolated between keys and held outside them)",
    )
    p.add_argument("--path-features", metavar="IDS", help="the group's features the path moves (source ids, e.g. 4,5,9; default all)")
    p.add_argument("--path-relative", action="store_true", help="read the --path points as offsets DX,DY,DZ instead of positions")
    p.add_argument(
        "--no-refine",
        action="store_true",
        help="do not refine the target patch to the feature's texel size (the thesis's insertion as written; vertex counts unchanged)",
    )
    p.add_argument("--overwrite", action="store_true", help="replace frames already in OUT_SEQ")
    p.add_argument("-o", "--output", type=Path, required=True, help="OUT_SEQ/ folder")
    p.set_defaults(func=_cmd_paste)

    p = sub.add_parser("render", help="contact sheet of frames, coloured by space-time feature or curvature", formatter_class=fmt)
    p.add_argument("seq", type=Path)
    p.add_argument(
        "--frames", type=ct.frames_slice(), metavar="A:B[:S]", help="frames to show, a Python slice (default: 12 spread over the sequence)"
    )
    p.add_argument("--features", type=Path, help="FEATURES.json: colour its features (re-detected with its parameters)")
    p.add_argument("--color", choices=("water", "curvature"), default="water", help="colouring without --features")
    p.add_argument("--size", type=ct.size_wxh(), default="320x240", help="tile size WxH (default 320x240)")
    p.add_argument("--columns", type=ct.count(64), default=None, help="tiles per row")
    p.add_argument("-o", "--output", type=Path, required=True, help="OUT.png")
    p.set_defaults(func=_cmd_render)

    p = sub.add_parser("temporality", help="is the animation stationary, transient or periodic? (thesis 4.1.1)", formatter_class=fmt)
    p.add_argument("seq", type=Path)
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--workers", type=ct.workers(), default=None, help="processes (default: CPU count)")
    p.set_defaults(func=_cmd_temporality)

    p = sub.add_parser("example", help="write a procedural liquid sequence (bumps with known tracks, Tessendorf ocean, loop)", formatter_class=fmt)
    p.add_argument("kind", choices=("bumps", "ocean", "periodic"))
    p.add_argument("--frames", type=ct.count(2000), default=None, help="number of frames (bumps 40, ocean 60)")
    p.add_argument("--seed", type=ct.seed(), default=0, help="random seed of the ocean's phases (default 0)")
    p.add_argument("--overwrite", action="store_true")
    p.add_argument("-o", "--output", type=Path, required=True, help="folder to write")
    p.set_defaults(func=ct.handler("smartshapes.examples.verbs:fluids_example"))

    parser.set_defaults(func=lambda args: (parser.print_help(), 0)[1])  # type: ignore[func-returns-value]
