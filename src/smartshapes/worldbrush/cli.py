"""``smartshapes worldbrush <verb>``: the pipette, the painting tools, interpolation, PCFs and renders.

Each verb parses its arguments, calls one function of the worldbrush API and writes its output
atomically. WORLD is a JSON world or a point CSV (``x,y[,type][,mark]`` with a ``# window:``
line); OUT.json is always a JSON world; the input files are never modified (an output path equal
to the input is refused).
"""

from __future__ import annotations

import argparse
import csv
import io
import re
from pathlib import Path
from typing import TYPE_CHECKING

from smartshapes.errors import BadInput
from smartshapes import cli_types as ct

if TYPE_CHECKING:
    import numpy as np

__all__ = ["register"]


def _seed(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=ct.seed(), default=0, help="random seed: the same seed gives the same result (default 0)")


def _zone(args, rect_attr: str = "rect", *, required: bool = True):
    from smartshapes.worldbrush.zones import parse_points, parse_rect, polygon_zone

    rect = getattr(args, rect_attr, None)
    poly = getattr(args, "polygon", None)
    if rect and poly:
        raise BadInput(f"give either --{rect_attr} or --polygon, not both")
    if rect:
        return parse_rect(rect, f"--{rect_attr}")
    if poly:
        return polygon_zone(parse_points(poly, "--polygon"))
    if required:
        raise BadInput(f"give the zone with --{rect_attr} X0,Y0,X1,Y1 (or --polygon 'x,y x,y ...')")
    return None


def _out(args, *, suffix: str) -> Path:
    out = Path(args.output)
    if out.suffix.lower() != suffix:
        raise BadInput(f"-o {out}: the output must be a {suffix} file")
    world = getattr(args, "world", None)
    if world is not None and Path(world).resolve() == out.resolve():
        raise BadInput(f"-o {out} is the input file; the input is never modified, choose another output name")
    return out


def _rng(args) -> np.random.Generator:
    import numpy as np

    return np.random.default_rng(args.seed)


def _counts(report: dict) -> str:
    types = report.get("types", {})
    return ", ".join(f"{t} {v['count']}" for t, v in types.items()) or "nothing"


# --- verbs ---------------------------------------------------------------------------------------
def _cmd_pipette(args) -> int:
    from smartshapes.worldbrush.color import pipette
    from smartshapes.worldbrush import io as wio

    world = wio.load_world(args.world)
    zone = _zone(args, "zone")
    types = [t for t in args.types.split(",") if t] if args.types else None
    interactions = args.interactions or None
    color = pipette(world, zone, args.name, types=types, interactions=interactions, source={"world": str(args.world)})
    if not args.no_calibrate:
        color = color.calibrated(rng=_rng(args), ratio=args.ratio, count=args.count, sweeps=args.sweeps)
    palette = wio.load_or_new_palette(args.palette)
    palette.add(color)
    wio.save_palette(palette, args.palette)
    dens = ", ".join(f"{t} {color.intensity[t]:.4g}/unit^2" for t in color.types)
    print(
        f"pipette: color {color.name!r} ({dens}; {len(color.active)} active descriptors{', calibrated' if color.model else ''}) saved to {args.palette}"
    )
    return 0


def _palette_color(args, name: str):
    from smartshapes.worldbrush import io as wio

    return wio.load_palette(args.palette).get(name)


def _cmd_paste(args) -> int:
    from smartshapes.worldbrush.tools import paste
    from smartshapes.worldbrush import io as wio

    out = _out(args, suffix=".json")
    world = wio.load_world(args.world)
    color = _palette_color(args, args.color)
    if args.tile is None and args.scheduler is None and args.workers is None:
        new, rep = paste(world, color, _zone(args), influence=args.influence, rng=_rng(args), graphs=not args.no_graphs)
    else:  # tiles with halos in checkerboard order, in-process or on a Dask cluster (smartshapes.distributed)
        from smartshapes.distributed import executor_from_args
        from smartshapes.worldbrush.tiling import parse_tile, tiled_paste

        with executor_from_args(args) as executor:
            new, rep = tiled_paste(
                world, color, _zone(args), influence=args.influence, rng=_rng(args), tile=parse_tile(args.tile), executor=executor, show_progress=True
            )
            where = "Dask" if executor is not None else "this process"
        g = rep["grid"]
        print(f"paste: {g['nx']}x{g['ny']} tiles of side {g['side']:.4g} (halo {g['halo']:.4g}) painted on {where}")
    wio.save_world(new, out)
    laid = f", {rep['graphs_laid']} graph pieces laid" if rep.get("graphs_laid") else ""
    print(f"paste: {args.color!r} into a zone of area {rep['zone_area']:.4g}: {_counts(rep)} elements{laid}; wrote {out}")
    return 0


def _cmd_brush(args) -> int:
    from smartshapes.worldbrush.tools import brush
    from smartshapes.worldbrush.zones import parse_points
    from smartshapes.worldbrush import io as wio

    out = _out(args, suffix=".json")
    world = wio.load_world(args.world)
    color = _palette_color(args, args.color)
    new, rep = brush(world, color, parse_points(args.stroke, "--stroke"), args.radius, spacing=args.spacing, rng=_rng(args), graph=args.graph)
    wio.save_world(new, out)
    added = sum(d["added"] for d in rep["dabs"])
    laid = f", the stroke laid as a {args.graph}" if args.graph else ""
    print(f"brush: {len(rep['dabs'])} dabs of radius {args.radius:g}, {added} elements added{laid}; wrote {out}")
    return 0


def _cmd_gradient(args) -> int:
    from smartshapes.worldbrush.tools import gradient
    from smartshapes.worldbrush import io as wio

    out = _out(args, suffix=".json")
    world = wio.load_world(args.world)
    pal = wio.load_palette(args.palette)
    new, rep = gradient(world, pal.get(args.from_color), pal.get(args.to_color), _zone(args), args.slices, axis=args.axis, rng=_rng(args))
    wio.save_world(new, out)
    print(f"gradient: {args.from_color!r} -> {args.to_color!r} in {args.slices} slices along {rep['axis']}; wrote {out}")
    return 0


def _cmd_stretch(args) -> int:
    from smartshapes.worldbrush.tools import stretch
    from smartshapes.worldbrush import io as wio

    out = _out(args, suffix=".json")
    world = wio.load_world(args.world)
    new, rep = stretch(world, _zone(args), args.axis, args.amount, rng=_rng(args))
    wio.save_world(new, out)
    print(
        f"stretch: cut found, {rep['moved']} elements moved by {args.amount:g} along {args.axis}, {rep['added']} synthesised in the gap; wrote {out}"
    )
    return 0


def _cmd_move(args) -> int:
    from smartshapes.worldbrush.tools import move
    from smartshapes.worldbrush.zones import parse_points
    from smartshapes.worldbrush import io as wio

    out = _out(args, suffix=".json")
    world = wio.load_world(args.world)
    by = parse_points(args.by, "--by")
    if len(by) != 1:
        raise BadInput(f"--by takes one displacement DX,DY, got {len(by)}")
    new, rep = move(world, _zone(args), by[0], steps=args.steps, rng=_rng(args))
    wio.save_world(new, out)
    print(
        f"move: {rep['selected']} selected, moved in {rep['steps']} steps; {rep['kept_identity']} kept their identity, {rep['discarded']} discarded "
        f"(up to {rep['most_discarded']} temporarily, {rep['restored']} restorations), {rep['replaced']} replaced at the destination; wrote {out}"
    )
    return 0


def _cmd_interpolate(args) -> int:
    from smartshapes.worldbrush.interpolation import interpolate_colors
    from smartshapes.worldbrush import io as wio

    pal = wio.load_palette(args.palette)
    c = interpolate_colors(pal.get(args.a), pal.get(args.b), args.t, name=args.name)
    pal.add(c)
    wio.save_palette(pal, args.palette)
    print(f"interpolate: color {c.name!r} = {args.a!r} -> {args.b!r} at t = {args.t:g}{' (paintable)' if c.model else ''}, saved to {args.palette}")
    return 0


def _cmd_pcf(args) -> int:
    from smartshapes.core.io import write_text_atomic
    from smartshapes.worldbrush.analysis import pcf_table
    from smartshapes.worldbrush import io as wio

    out = _out(args, suffix=".csv")
    world = wio.load_world(args.world)
    tab = pcf_table(world, args.type, b=args.vs, zone=_zone(args, "zone", required=False), rmax=args.rmax)
    buf = io.StringIO()
    buf.write(
        f"# pair correlation function of {args.type}{' against ' + args.vs if args.vs else ''} in {args.world}; kernel estimate, spatstat conventions\n"
    )
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["r", "g_translate", "g_iso"])
    for row in zip(*(tab[k] for k in ("r", "g_translate", "g_iso"))):
        w.writerow([repr(float(v)) for v in row])
    write_text_atomic(out, buf.getvalue())
    print(f"pcf: {len(tab['r'])} radii up to {tab['r'][-1]:g}; wrote {out}")
    return 0


def _cmd_render(args) -> int:
    from smartshapes.worldbrush.render import render_png
    from smartshapes.worldbrush import io as wio

    out = _out(args, suffix=".png")
    world = wio.load_world(args.world)
    render_png(world, out, width=args.width)
    print(f"render: {len(world)} elements; wrote {out}")
    return 0


# --- registration --------------------------------------------------------------------------------
def register(parser: argparse.ArgumentParser) -> None:
    """Add the worldbrush verbs to the ``smartshapes worldbrush`` sub-parser."""
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    parser.set_defaults(func=lambda args, _p=parser: (_p.print_help(), 0)[1])

    def verb(name: str, help: str, func) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help, description=help)
        p.set_defaults(func=func)
        # coordinates such as "--rect -1,0,2,3" or "--by -0.5,0" are values, not options
        p._negative_number_matcher = re.compile(r"^-\.?\d")
        return p

    p = verb("pipette", "learn a color (PCF/GCF/MCF descriptors of a zone) and store it in a palette", _cmd_pipette)
    p.add_argument("world", help="JSON world or point CSV")
    p.add_argument("--zone", type=ct.vector_text(4, names="X0,Y0,X1,Y1"), help="the zone to learn from, X0,Y0,X1,Y1")
    p.add_argument("--polygon", type=ct.points_text(min_points=3), help="or a closed polygon 'x,y x,y x,y ...'")
    p.add_argument("--name", required=True, help="name of the color in the palette")
    p.add_argument("--palette", required=True, type=Path, help="palette JSON (created if missing)")
    p.add_argument("--types", help="comma-separated types to learn (default: all types in the zone)")
    p.add_argument(
        "--interactions",
        help="interaction matrix: 'auto' (significant descriptors) or 'A:pcf:B,A:gcf:ROADS,...' (default: PCFs on self and lower types)",
    )
    p.add_argument(
        "--ratio", default="geyer-moller", choices=["geyer-moller", "balanced"], help="acceptance ratio the color paints with (default geyer-moller)"
    )
    p.add_argument("--count", default="fixed", choices=["fixed", "free"], help="count control (default fixed: births and deaths paired)")
    p.add_argument("--sweeps", type=ct.count(10_000), default=60, help="Metropolis-Hastings proposals per element (default 60)")
    p.add_argument("--no-calibrate", action="store_true", help="store the descriptors only (calibrate later)")
    _seed(p)

    p = verb("paste", "synthesise a color in a rectangle or polygon (with an optional influence margin)", _cmd_paste)
    p.add_argument("world", help="JSON world or point CSV (x,y[,type][,mark] with a '# window:' line)")
    p.add_argument("--palette", required=True, type=Path, help="palette JSON written by the pipette")
    p.add_argument("--color", required=True, help="color name in the palette")
    p.add_argument("--rect", type=ct.vector_text(4, names="X0,Y0,X1,Y1"), help="synthesis zone X0,Y0,X1,Y1")
    p.add_argument("--polygon", type=ct.points_text(min_points=3), help="or a closed polygon 'x,y x,y x,y ...'")
    p.add_argument("--influence", type=ct.nonnegative(), default=0.0, help="influence margin width around the zone (default 0)")
    p.add_argument(
        "--no-graphs",
        action="store_true",
        help="do not lay the color's roads and rivers in the zone (by default a color learned with graphs lays them first)",
    )
    p.add_argument(
        "--tile",
        type=ct.positive_or_auto(),
        default=None,
        metavar="SIDE|auto",
        help="paint a large zone in tiles with halos (implied by --scheduler/--workers)",
    )
    from smartshapes.distributed.cluster import add_cluster_options

    add_cluster_options(p)
    p.add_argument("-o", "--output", required=True, help="output JSON world")
    _seed(p)

    p = verb("brush", "paint a color along a stroke of circular dabs", _cmd_brush)
    p.add_argument("world", help="JSON world or point CSV (x,y[,type][,mark] with a '# window:' line)")
    p.add_argument("--palette", required=True, type=Path, help="palette JSON written by the pipette")
    p.add_argument("--color", required=True, help="color name in the palette")
    p.add_argument("--stroke", required=True, type=ct.points_text(), help="stroke points 'x,y x,y ...'")
    p.add_argument("--radius", required=True, type=ct.positive(), help="dab radius")
    p.add_argument("--spacing", type=ct.positive(), default=None, help="distance between dabs (default: the radius)")
    p.add_argument(
        "--graph",
        default=None,
        metavar="TYPE",
        help="also lay the stroke as a graph of this type (road, river); the color's elements follow their GCF to it",
    )
    p.add_argument("-o", "--output", required=True, help="output JSON world")
    _seed(p)

    p = verb("gradient", "paint a gradient between two colors across a rectangle, slice by slice", _cmd_gradient)
    p.add_argument("world", help="JSON world or point CSV (x,y[,type][,mark] with a '# window:' line)")
    p.add_argument("--palette", required=True, type=Path, help="palette JSON written by the pipette")
    p.add_argument("--from", dest="from_color", required=True, help="color at the low side")
    p.add_argument("--to", dest="to_color", required=True, help="color at the high side")
    p.add_argument("--rect", required=True, type=ct.vector_text(4, names="X0,Y0,X1,Y1"), help="X0,Y0,X1,Y1")
    p.add_argument("--slices", required=True, type=ct.count(256), help="number of slices")
    p.add_argument("--axis", choices=["x", "y"], default=None, help="gradient direction (default: the longer side)")
    p.add_argument("-o", "--output", required=True, help="output JSON world")
    _seed(p)

    p = verb("stretch", "open a seam-carving cut in a selection and fill the gap with its color", _cmd_stretch)
    p.add_argument("world", help="JSON world or point CSV (x,y[,type][,mark] with a '# window:' line)")
    p.add_argument("--rect", required=True, type=ct.vector_text(4, names="X0,Y0,X1,Y1"), help="the selection X0,Y0,X1,Y1")
    p.add_argument("--axis", required=True, choices=["x", "y"], help="stretch direction")
    p.add_argument("--amount", required=True, type=ct.positive(), help="stretch distance")
    p.add_argument("-o", "--output", required=True, help="output JSON world")
    _seed(p)

    p = verb(
        "move",
        "move a selection in small steps, keeping its color (displacement-only Metropolis-Hastings; elements under it hidden only while it passes)",
        _cmd_move,
    )
    p.add_argument("world", help="JSON world or point CSV (x,y[,type][,mark] with a '# window:' line)")
    p.add_argument("--rect", required=True, type=ct.vector_text(4, names="X0,Y0,X1,Y1"), help="the selection X0,Y0,X1,Y1")
    p.add_argument("--by", required=True, type=ct.vector_text(2, names="DX,DY"), help="displacement DX,DY")
    p.add_argument(
        "--steps",
        type=ct.count(100_000),
        default=None,
        help="move in N equal small steps (default: steps of at most half the mean spacing; 1 = one jump)",
    )
    p.add_argument("-o", "--output", required=True, help="output JSON world")
    _seed(p)

    p = verb("interpolate", "blend two palette colors by 1D optimal transport of their histograms", _cmd_interpolate)
    p.add_argument("--palette", required=True, type=Path, help="palette JSON written by the pipette")
    p.add_argument("a", help="color at t = 0")
    p.add_argument("b", help="color at t = 1")
    p.add_argument("--t", required=True, type=ct.fraction(), help="interpolation parameter in [0, 1]")
    p.add_argument("--name", required=True, help="name of the new color")

    p = verb("pcf", "kernel pair correlation function of a type (or against another type) to CSV", _cmd_pcf)
    p.add_argument("world", help="JSON world or point CSV (x,y[,type][,mark] with a '# window:' line)")
    p.add_argument("--type", required=True, help="the type")
    p.add_argument("--vs", default=None, help="the other type (cross PCF, spatstat pcfcross)")
    p.add_argument("--zone", default=None, type=ct.vector_text(4, names="X0,Y0,X1,Y1"), help="rectangle X0,Y0,X1,Y1 (default: the world extent)")
    p.add_argument("--rmax", type=ct.positive(), default=None, help="largest r (default: a quarter of the zone's smaller side)")
    p.add_argument("-o", "--output", required=True, help="output CSV")

    p = verb("render", "render the world from above to a PNG", _cmd_render)
    p.add_argument("world", help="JSON world or point CSV (x,y[,type][,mark] with a '# window:' line)")
    p.add_argument("--width", type=ct.integer(16, 16384), default=800, help="image width in pixels (default 800)")
    p.add_argument("-o", "--output", required=True, help="output PNG")
