"""``smartshapes parts ...``: shape graphs, rule tables, matching cuts, swaps and variations (thesis 3.2).

Verbs (each is argument parsing, one call into :mod:`smartshapes.parts`, and output)::

    smartshapes parts graph ASSEMBLY [--labels L.json] -o GRAPH.json
    smartshapes parts rules GRAPH.json [GRAPH.json ...] -o RULES.json
    smartshapes parts cuts A [B] [--q 0|1|2] [--max-length L] -o CUTS.json
    smartshapes parts swap A B --cut K -o OUTDIR
    smartshapes parts vary A [B] --mode cross|in|structural [--count N] [--seed S] -o OUTDIR
    smartshapes parts check GRAPH.json --rules RULES.json
    smartshapes parts render GRAPH.json|GLB|MPD [--outline ID ...] [--views 3] -o OUT.png
    smartshapes parts generate KIND [--seed S] [--size N] -o NAME
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from smartshapes.errors import BadInput
from smartshapes import cli_types as ct
from smartshapes.core.folders import atomic_folder

__all__ = ["register"]


def _load_opts(p: argparse.ArgumentParser, *, labels: bool = True) -> None:
    if labels:
        p.add_argument(
            "--labels",
            type=Path,
            default=None,
            help="JSON sidecar with part labels / connections / rigid parts (default: <stem>.labels.json if present)",
        )
    p.add_argument(
        "--library", type=Path, default=None, help="LDraw library folder holding parts/ and p/ (default: $LDRAWDIR, else the folder above the model)"
    )
    p.add_argument("--skip", nargs="*", default=[], metavar="TYPE", help="part types to leave out (e.g. Minifig)")
    p.add_argument(
        "--rigid", default=None, help="'all', 'none' or comma-separated types/ids the skinning keeps rigid (default: LDraw all, else the sidecar's)"
    )
    p.add_argument(
        "--contact-tol",
        type=ct.fraction(hi_open=True),
        default=None,
        help="contact tolerance as a fraction of the smaller part's box diagonal (default 0.02)",
    )
    p.add_argument(
        "--max-parts",
        type=ct.count(10**9),
        default=None,
        help="LDraw: most part instances a model may expand to through its sub-models (default 200000)",
    )


def _search_opts(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--q",
        type=ct.integer(0, 4),
        default=1,
        choices=range(0, 5),
        metavar="{0,1,2,...}",
        help="ordering violations (dummy edges) allowed in each dual graph (default 1)",
    )
    p.add_argument("--max-length", type=ct.count(64), default=8, help="longest cut, in connections crossed (default 8)")
    p.add_argument(
        "--method", choices=("join", "dfs"), default="join", help="join: per-graph DFS joined on type sequences (fast); dfs: Algorithm 1 in lockstep"
    )


def _rigid(value: str | None):
    if value is None:
        return None
    if value in ("all", "none"):
        return value
    return [x.strip() for x in value.split(",") if x.strip()]


def _load(path: Path, args: argparse.Namespace, *, labels: Path | None = None):
    from smartshapes.parts.assembly import load_assembly

    return load_assembly(
        path,
        labels=labels,
        library=args.library,
        rigid=_rigid(args.rigid),
        contact_tol=args.contact_tol,
        skip_types=args.skip,
        max_parts=getattr(args, "max_parts", None),
    )


def _write_json(path: Path, obj) -> Path:
    from smartshapes.core.io import write_json_atomic

    return write_json_atomic(path, obj, indent=1)


# --- verbs ---------------------------------------------------------------------------------------
def _cmd_graph(args: argparse.Namespace) -> int:
    from smartshapes.parts.shape_graph import save_graph

    asm = _load(args.assembly, args, labels=args.labels)
    g = asm.graph
    out = save_graph(g, args.output)
    print(f"{args.assembly}: {g.n} parts, {len(g.edges)} connections, {len(set(g.types))} types -> {out}")
    return 0


def _cmd_rules(args: argparse.Namespace) -> int:
    from smartshapes.parts.shape_graph import learn_rules, load_graph, save_rules

    R = learn_rules(load_graph(p) for p in args.graphs)
    out = save_rules(R, args.output)
    print(f"rules from {len(args.graphs)} graph(s): {len(R.types)} types, {len(R.pairs)} allowed type pairs -> {out}")
    return 0


def _cmd_cuts(args: argparse.Namespace) -> int:
    from smartshapes.parts.matching import matching_cuts

    a = _load(args.a, args)
    b = _load(args.b, args) if args.b is not None else None
    s = matching_cuts(a.graph, b.graph if b is not None else None, q=args.q, max_length=args.max_length, method=args.method, max_cuts=args.max_cuts)
    d = s.to_dict(a.graph, (b or a).graph)
    out = _write_json(args.output, d)
    where = f"{a.name} and {b.name}" if b is not None else f"{a.name} (in-object)"
    print(f"{len(s.cuts)} matching cuts between {where} (q={args.q}, length <= {args.max_length}) in {s.seconds:.3f} s -> {out}")
    return 0


def _pick_cut(args: argparse.Namespace, a, b):
    from smartshapes.parts.matching import MatchingCut, matching_cuts

    if args.cuts is not None:
        from smartshapes.parts.shape_graph import read_json

        d = read_json(args.cuts, "cuts file")
        cuts = d.get("cuts") if isinstance(d, dict) else None
        if not isinstance(cuts, list):
            raise BadInput(f"{args.cuts}: not a cuts file (write it with 'smartshapes parts cuts')")
        if not 0 <= args.cut < len(cuts):
            raise BadInput(f"--cut {args.cut}: {args.cuts} lists {len(cuts)} cuts (0..{len(cuts) - 1})")
        from smartshapes.core.validate import guarded

        return guarded(args.cuts, "cuts file", lambda: MatchingCut.from_dict(cuts[args.cut], a.graph, (b or a).graph, where=str(args.cuts)), doc=d)
    s = matching_cuts(a.graph, b.graph if b is not None else None, q=args.q, max_length=args.max_length, method=args.method)
    if not s.cuts:
        raise BadInput(
            f"no matching cut between {a.name} and {(b or a).name} with q={args.q}, length <= {args.max_length}; try a larger --q or --max-length"
        )
    if not 0 <= args.cut < len(s.cuts):
        raise BadInput(f"--cut {args.cut}: there are {len(s.cuts)} matching cuts (0..{len(s.cuts) - 1}); list them with 'smartshapes parts cuts'")
    return s.cuts[args.cut]


def _cmd_swap(args: argparse.Namespace) -> int:
    from smartshapes.parts.assembly import save_assembly
    from smartshapes.parts.substitute import in_object_swap, swap

    a = _load(args.a, args)
    b = _load(args.b, args) if args.b is not None else None
    cut = _pick_cut(args, a, b)
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise BadInput(f"{out}: -o must be a folder (a file has this name)")
    if not out.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
    if b is None:
        results = [in_object_swap(a, cut, structural=args.structural, name=f"{a.name}_swap{args.cut}")]
    else:
        results = list(swap(a, b, cut, structural=args.structural, names=(f"{a.name}_swap{args.cut}", f"{b.name}_swap{args.cut}")))
    report = []
    with atomic_folder(out, carry=lambda name: True) as tmp:  # OUTDIR is swapped in whole (core.folders)
        for r in results:
            files = _save_result(r, tmp / _safe(r.assembly.name))
            report.append({**r.summary(), **files})
            print(
                f"{out / files['graph']} ({r.assembly.n} parts; distortion {r.distortion['score']:.3g}; frames land within {r.errors['mapped']['origin_max']:.3g})"
            )
        _write_json(tmp / "swap.json", {"cut": cut.to_dict(a.graph, (b or a).graph), "results": report})
    return 0


def _save_result(r, base: Path) -> dict[str, str]:
    """GLB + graph JSON (with the swap's part ids) and, for LDraw parts, an ``.mpd``."""
    from smartshapes.parts.assembly import save_assembly

    glb, js = save_assembly(r.assembly, base, extra={"swap": {"inserted": list(r.inserted), "removed": list(r.removed), "mode": r.mode}})
    files = {"glb": glb.name, "graph": js.name}
    if r.assembly.graph.units == "LDU" and (r.assembly.graph.codes >= 0).all():
        from smartshapes.parts.ldraw_write import save_mpd

        files["mpd"] = save_mpd(r.assembly, base.with_name(base.name + ".mpd")).name
    return files


def _safe(name: str) -> str:
    import re

    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_") or "result"


def _cmd_vary_many(args: argparse.Namespace) -> int:
    """``smartshapes parts vary [A [B]] [--pairs FILE] [--scheduler ADDR | --workers N]``: the batch path of the verb."""
    from smartshapes.core.io import write_json_atomic
    from smartshapes.distributed import executor_from_args
    from smartshapes.parts.batch import read_pairs, vary_many
    from smartshapes.parts.assembly import save_assembly

    pairs: list = read_pairs(args.pairs) if args.pairs is not None else []
    if args.a is not None:
        pairs.insert(0, (str(args.a), str(args.b) if args.b is not None else None))
    if not pairs:
        raise BadInput("give the assemblies A [B], or --pairs FILE listing one 'A [B]' per line")
    load = {"library": args.library, "rigid": _rigid(args.rigid), "contact_tol": args.contact_tol, "skip_types": args.skip}
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise BadInput(f"{out}: -o must be a folder (a file has this name)")
    with executor_from_args(args) as executor:
        rep = vary_many(
            pairs,
            mode=args.mode,
            count=args.count,
            seed=args.seed,
            total=args.total,
            executor=executor,
            load=load,
            show_progress=True,
            q=args.q,
            max_length=args.max_length,
            rounds=args.rounds,
            validators=args.validators,
            max_distortion=args.max_distortion,
            keep=args.keep,
            change=args.change,
        )
        where = "on Dask" if executor is not None else "in this process"
    out.mkdir(parents=True, exist_ok=True)
    for _, v in rep.variations:
        save_assembly(v.assembly, out / v.assembly.name)
    write_json_atomic(out / "vary.json", rep.to_dict(), indent=1)
    c = rep.counts
    print(
        f"{len(rep.variations)} distinct valid {args.mode} variations of {len(pairs)} pairs {where} ({c.get('tried', 0)} swaps tried, "
        f"{c['duplicates_across_pairs']} duplicates across pairs dropped) in {rep.seconds:.1f} s -> {out}"
    )
    return 0


def _cmd_vary(args: argparse.Namespace) -> int:
    from smartshapes.parts.assembly import save_assembly
    from smartshapes.parts.variation import vary

    if args.pairs is not None or args.scheduler is not None or args.workers is not None:
        return _cmd_vary_many(args)  # many pairs, optionally on Dask (issue 8)
    if args.a is None:
        raise BadInput("give the assemblies A [B] (or --pairs FILE)")
    from smartshapes.parts.plausibility import CHECKS, Bounds

    checks = CHECKS if args.checks is None else tuple(args.checks)
    bounds = Bounds(
        max_fraction=args.max_fraction, allow_large=args.allow_large, part_bound=args.part_bound, max_size_ratio=args.max_size_ratio, checks=checks
    )
    a = _load(args.a, args)
    b = _load(args.b, args) if args.b is not None else None
    rep = vary(
        a,
        b,
        mode=args.mode,
        count=args.count,
        seed=args.seed,
        q=args.q,
        max_length=args.max_length,
        rounds=args.rounds,
        validators=args.validators,
        max_distortion=args.max_distortion,
        keep=args.keep,
        change=args.change,
        progress=True,
        bounds=bounds,
        levels=args.levels,
        max_cuts_per_pair=args.max_candidates,
    )
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise BadInput(f"{out}: -o must be a folder (a file has this name)")
    if not out.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_folder(out, carry=lambda name: True) as tmp:  # OUTDIR is swapped in whole (core.folders)
        files = [_save_result(v.swap, tmp / v.assembly.name) for v in rep.variations]
        if args.render:
            from smartshapes.parts.render import render_views, save_png

            for v, f in zip(rep.variations, files):
                f["png"] = save_png(
                    render_views(v.assembly, outline=v.swap.inserted, title=f"{v.assembly.name}: {v.cut.get('level')} swap, inserted parts outlined"),
                    tmp / f"{v.assembly.name}.png",
                ).name
        d = rep.to_dict()
        for vd, f in zip(d["variations"], files):
            vd["files"] = f
        _write_json(tmp / "vary.json", d)
    c = rep.counts
    rejected = ", ".join(f"{k[len('rejected_') :]} {v}" for k, v in c.items() if k.startswith("rejected_") and v)
    print(
        f"{len(rep.variations)} distinct plausible {args.mode} variations ({c['tried']} swaps tried, {c['duplicates']} duplicates, "
        f"{c['rule_violations']} against the rules, {c['implausible']} implausible{f' ({rejected})' if rejected else ''}, "
        f"{c['invalid']} rejected by validators or not docking, {c['too_distorted']} too distorted) in {rep.seconds:.1f} s -> {out}"
    )
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    from smartshapes.parts.render import VIEWS, render_views, save_png
    from smartshapes.parts.shape_graph import read_json

    path = Path(args.input)
    outline = args.outline
    if outline is None and path.name.lower().endswith(".json"):
        d = read_json(path, "shape graph")
        sw = d.get("swap") if isinstance(d, dict) else None
        if isinstance(sw, dict) and isinstance(sw.get("inserted"), list):
            outline = [str(x) for x in sw["inserted"]]
    elif outline is None and path.suffix.lower() == ".glb" and path.with_name(path.stem + ".graph.json").is_file():
        path = path.with_name(path.stem + ".graph.json")
        return _cmd_render(argparse.Namespace(**{**vars(args), "input": path}))
    asm = _load(path, args)
    unknown = set(outline or ()) - set(asm.graph.ids)
    if args.outline is not None and unknown:
        raise BadInput(f"--outline: {', '.join(sorted(unknown)[:5])} are not parts of {asm.name}")
    views = VIEWS[: args.views]
    png = save_png(render_views(asm, size=args.size, views=views, outline=outline, title=args.title or f"{asm.name}: {asm.n} parts"), args.output)
    print(f"{path}: {asm.n} parts, {len(views)} views{f', {len(outline)} parts outlined' if outline else ''} -> {png}")
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    from smartshapes.parts.assembly import load_assembly
    from smartshapes.parts.shape_graph import check, load_graph, load_rules

    R = load_rules(args.rules)
    g = load_graph(args.graph) if str(args.graph).lower().endswith(".json") else load_assembly(args.graph).graph
    v = check(g, R)
    json.dump({"graph": str(args.graph), "rules": str(args.rules), "ok": not v, "violations": v}, sys.stdout, indent=1)
    sys.stdout.write("\n")
    return 1 if v else 0


def register(parser: argparse.ArgumentParser) -> None:
    """Fill the ``smartshapes parts`` sub-parser with its verbs."""
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    p = sub.add_parser("graph", help="the shape graph of an assembly: typed parts and their connections (3.2.1.1)")
    p.add_argument("assembly", type=Path, help="LDraw .ldr/.mpd, GLB/glTF/OBJ (one node/group per part), PLY/STL/OFF (components), or a .graph.json")
    _load_opts(p)
    p.add_argument("-o", "--output", type=Path, required=True, help="GRAPH.json to write")
    p.set_defaults(func=_cmd_graph)

    p = sub.add_parser("rules", help="learn the rule table R (allowed type pairs, docking signatures) from graphs (Fig. 3.10)")
    p.add_argument("graphs", type=Path, nargs="+", help="GRAPH.json files")
    p.add_argument("-o", "--output", type=Path, required=True, help="RULES.json to write")
    p.set_defaults(func=_cmd_rules)

    p = sub.add_parser("cuts", help="matching cuts between two assemblies (or within one): Algorithm 1 on the dual graphs")
    p.add_argument("a", type=Path, help="assembly or graph A")
    p.add_argument("b", type=Path, nargs="?", default=None, help="assembly or graph B (omit: in-object cuts of A)")
    _load_opts(p, labels=False)
    _search_opts(p)
    p.add_argument("--max-cuts", type=ct.count(10**7), default=None, help="write at most this many cuts (best first)")
    p.add_argument("-o", "--output", type=Path, required=True, help="CUTS.json to write")
    p.set_defaults(func=_cmd_cuts)

    p = sub.add_parser("swap", help="swap the replaceable subgraphs of one matching cut: A' and B' as GLB + graph JSON")
    p.add_argument("a", type=Path)
    p.add_argument("b", type=Path, nargs="?", default=None, help="omit for an in-object swap")
    _load_opts(p, labels=False)
    _search_opts(p)
    p.add_argument(
        "--cut", type=ct.integer(0, 10**9), required=True, help="index of the cut (as listed by 'parts cuts' with the same --q/--max-length)"
    )
    p.add_argument("--cuts", type=Path, default=None, help="read the cut from this CUTS.json instead of searching again")
    p.add_argument("--structural", action="store_true", help="structural variation: keep the host's own part shapes (3.2.4.3)")
    p.add_argument("-o", "--output", type=Path, required=True, help="output folder")
    p.set_defaults(func=_cmd_swap)

    p = sub.add_parser("vary", help="many distinct valid variations by iterated substitution (cross, in-object or structural)")
    p.add_argument("a", type=Path, nargs="?", default=None, help="assembly A (optional with --pairs)")
    p.add_argument("b", type=Path, nargs="?", default=None)
    _load_opts(p, labels=False)
    _search_opts(p)
    p.add_argument("--mode", choices=("cross", "in", "structural"), required=True, help="cross-object (needs B), in-object, or structural variation")
    p.add_argument("--count", type=ct.count(10_000), default=10, help="most variations (default 10)")
    p.add_argument("--rounds", type=ct.count(100), default=3, help="results feed back as inputs this many times at most (default 3)")
    p.add_argument("--seed", type=ct.seed(), default=0, help="random seed of the order cuts are tried in (default 0)")
    p.add_argument(
        "--validators", nargs="*", default=["connected"], help="global validators: connected, entry-exit, no-collision (default connected)"
    )
    p.add_argument("--max-distortion", type=ct.nonnegative(1e12), default=None, help="reject swaps whose distortion score is above this")
    p.add_argument("--keep", nargs="*", default=[], metavar="ID", help="part ids of A that must stay")
    p.add_argument("--change", nargs="*", default=[], metavar="ID", help="part ids of A of which at least one must be replaced")
    p.add_argument("--allow-large", action="store_true", help="let S1 or S2 be more than half of its model")
    p.add_argument("--max-fraction", type=ct.fraction(), default=0.5, help="most share of its model S1 or S2 may be (default 0.5)")
    p.add_argument("--part-bound", type=ct.nonnegative(100.0), default=0.3, help="most relative change of the part count (default 0.3: +-30%%)")
    p.add_argument("--max-size-ratio", type=ct.positive(hi=1e6), default=2.0, help="most ratio of the box diagonals of S1 and S2 (default 2)")
    p.add_argument(
        "--checks",
        nargs="*",
        default=None,
        metavar="CHECK",
        help="plausibility checks to run (default all: disjoint size part-count fit interpenetration attachments connected; none: --checks)",
    )
    p.add_argument(
        "--levels",
        nargs="*",
        default=None,
        metavar="LEVEL",
        help="candidate levels: substructure level bridge cut (default all for LDraw; cut bridge otherwise)",
    )
    p.add_argument("--max-candidates", type=ct.count(10**6), default=200, help="candidates tried per pair of assemblies (default 200)")
    p.add_argument("--render", action="store_true", help="also write NAME.png: three views, the inserted parts outlined")
    p.add_argument("--pairs", type=Path, default=None, help="a file listing one 'A [B]' pair per line: vary each, drop duplicates across pairs")
    p.add_argument("--total", type=ct.count(10**7), default=None, help="with --pairs: most variations kept over all pairs")
    from smartshapes.distributed.cluster import add_cluster_options

    add_cluster_options(p)
    p.add_argument("-o", "--output", type=Path, required=True, help="output folder")
    p.set_defaults(func=_cmd_vary)

    p = sub.add_parser("check", help="violations of a rule table by a graph, as JSON; exit 1 if any")
    p.add_argument("graph", type=Path, help="GRAPH.json (or an assembly)")
    p.add_argument("--rules", type=Path, required=True, help="RULES.json")
    p.set_defaults(func=_cmd_check)

    p = sub.add_parser("render", help="a PNG of an assembly from two or three sides, parts in their (LDraw) colours, swapped parts outlined")
    p.add_argument("input", type=Path, help="GRAPH.json (with its GLB), GLB, or an LDraw .ldr/.mpd")
    _load_opts(p)
    p.add_argument(
        "--outline", nargs="*", default=None, metavar="ID", help="part ids to outline (default: the inserted parts a vary/swap result records)"
    )
    p.add_argument("--views", type=ct.integer(1, 3), default=3, choices=(1, 2, 3), help="number of views (default 3)")
    p.add_argument("--size", type=ct.integer(32, 4096), default=420, help="pixels per view (default 420)")
    p.add_argument("--title", default=None, help="caption (default: name and part count)")
    p.add_argument("-o", "--output", type=Path, required=True, help="OUT.png to write")
    p.set_defaults(func=_cmd_render)

    p = sub.add_parser("generate", help="write a procedural assembly (ball_track, racetrack, castle, playground) as GLB + graph JSON")
    p.add_argument("kind", choices=("ball_track", "racetrack", "castle", "playground"))
    p.add_argument("--seed", type=ct.seed(), default=0, help="random seed (default 0)")
    p.add_argument("--size", type=ct.count(1000), default=None, help="segments / road pieces / towers / platforms")
    p.add_argument("-o", "--output", type=Path, required=True, help="NAME (writes NAME.glb and NAME.graph.json)")
    p.set_defaults(func=ct.handler("smartshapes.examples.verbs:parts_generate"))
    parser.set_defaults(func=lambda args, _p=parser: (_p.print_help(), 0)[1])
