"""Issue 12 speed targets on LEGO sets: ``parts graph`` of a 2,400-part set, ``vary --count 5`` on a 720-part set.

There is no 2,400-part or 700-part set in the shared bundle, so the script builds them in a
temporary folder from the shared Forestmen's Crossing (240 parts): an MPD whose main model places
the crossing's main sub-model 10 times (2,400 parts) or 3 times (720 parts) side by side, followed
by the crossing's own sub-files (nothing is copied into the repository).

For each target it prints the wall time of the CLI (a fresh process: imports, reading, writing)
and the CPU time of the same work in one process, best of ``--repeat``, against a baseline run in
the same session:

* ``parts graph``: the connection graph from connection geometry (studs in anti-studs, contact
  only where nothing mates; the on-disk part cache cold, then warm) against the earlier contact
  graph (every pair of touching parts, the world-frame surface test over all parts);
* ``parts vary --mode in --count 5``: every candidate level against the brick-level matching cuts
  alone (``--levels cut``, the thesis's search), with the plausibility checks on in both.

With ``--pictures DIR`` it also renders, for the Truck and Forestmen's Crossing (in-object) and the
two tractors (cross-object), each input and its variations in three views with the inserted parts
outlined (the pictures of BENCHMARKS.md).

Run: ``PYTHONPATH=src python bench/parts_ldraw.py [--repeat 3] [--pictures docs/parts]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _shared() -> Path:
    env = os.environ.get("SMARTSHAPES_SHARED")
    root = Path(env) if env else REPO.parent / "shared"
    root = root.parent if root.name == "data" else root
    return root / "data" / "ldraw"


def build(n: int, cols: int, path: Path) -> Path:
    """An MPD placing the crossing's main model ``n`` times on a grid of ``cols`` columns."""
    src = (_shared() / "models" / "6071 - Forestmens Crossing.mpd").read_text(encoding="latin-1")
    lines = ["0 FILE big.ldr", f"0 Forestmen's Crossing x{n}", "0 Name: big.ldr", ""]
    for k in range(n):
        lines.append(f"1 16 {(k % cols) * 800} 0 {(k // cols) * 500} 1 0 0 0 1 0 0 0 1 6071 - main.ldr")
    lines.append("0 NOFILE")
    path.write_text("\n".join(lines) + "\n" + src, encoding="latin-1")
    return path


def cli(args: list[str], env: dict) -> tuple[float, float]:
    """``(wall, CPU)`` seconds of one CLI run in a fresh process (CPU: user + system of the child)."""
    import resource

    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "smartshapes.cli", "-q", *args], check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def best(runs: list[tuple[float, float]]) -> tuple[float, float]:
    return min(w for w, _ in runs), min(c for _, c in runs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--pictures", type=Path, default=None, help="write the pictures of BENCHMARKS.md into this folder")
    ap.add_argument("--no-timing", action="store_true", help="only the pictures")
    args = ap.parse_args()
    lib = _shared()
    if not (lib / "models").is_dir():
        sys.exit(f"the shared LDraw bundle is not at {lib} (set SMARTSHAPES_SHARED)")
    if not args.no_timing:
        with tempfile.TemporaryDirectory() as td:
            timing(Path(td), lib, args)
    pictures(lib, args)


def timing(td: Path, lib: Path, args) -> None:
    from smartshapes.parts.assembly import load_assembly
    from smartshapes.parts.contact import detect_contacts
    from smartshapes.parts.ldraw import read_ldraw
    from smartshapes.parts.variation import vary

    big, mid = build(10, 5, td / "crossing_x10.mpd"), build(3, 3, td / "crossing_x3.mpd")
    cache = td / "cache"
    env = {**os.environ, "PYTHONPATH": str(REPO / "src"), "SMARTSHAPES_CACHE": str(cache), "LDRAWDIR": str(lib)}
    os.environ["SMARTSHAPES_CACHE"] = str(cache)
    # --- parts graph, 2,400 parts
    cold = cli(["parts", "graph", str(big), "-o", str(td / "g.json")], env)
    warm = best([cli(["parts", "graph", str(big), "-o", str(td / "g.json")], env) for _ in range(args.repeat)])
    cpu = []
    for _ in range(args.repeat):
        t = time.process_time()
        a = load_assembly(big, library=lib)
        cpu.append(time.process_time() - t)
    m = read_ldraw(big, library=lib)
    t = time.process_time()
    E = detect_contacts([p.vertices for p in m.parts], [p.faces for p in m.parts])
    base = time.process_time() - t
    print(
        f"parts_ldraw graph parts={a.n} connections={len(a.graph.edges)} (studs {a.graph.kinds.count('stud')}) "
        f"cli_cold wall={cold[0]:.2f}s cpu={cold[1]:.2f}s cli_warm wall={warm[0]:.2f}s cpu={warm[1]:.2f}s "
        f"api_cpu={min(cpu):.2f}s baseline_contact_graph_cpu={base:.2f}s ({len(E)} touching pairs) ratio={base / min(cpu):.2f} load={os.getloadavg()[0]:.1f}",
        flush=True,
    )
    # --- vary --count 5, 720 parts
    b = load_assembly(mid, library=lib)
    for levels, label in ((None, "all levels"), (("cut",), "baseline: brick-level matching cuts only")):
        extra = [] if levels is None else ["--levels", *levels]
        wall, ccpu = best(
            [cli(["parts", "vary", str(mid), "--mode", "in", "--count", "5", "-o", str(td / "v"), *extra], env) for _ in range(args.repeat)]
        )
        cpu = []
        for _ in range(args.repeat):
            t = time.process_time()
            rep = vary(b, mode="in", count=5, seed=0, levels=levels)
            cpu.append(time.process_time() - t)
        types = [min(len(v.cut["s1_types"]), len(v.cut["s2_types"])) for v in rep.variations]
        print(
            f"parts_ldraw vary parts={b.n} {label}: variations={len(rep.variations)} multi_type={sum(t >= 2 for t in types)} tried={rep.counts['tried']} "
            f"cli wall={wall:.2f}s cpu={ccpu:.2f}s api_cpu={min(cpu):.2f}s load={os.getloadavg()[0]:.1f}",
            flush=True,
        )


def pictures(lib: Path, args) -> None:
    from smartshapes.parts.assembly import load_assembly
    from smartshapes.parts.variation import vary

    if args.pictures is not None:
        import io

        from PIL import Image

        from smartshapes.parts.render import render_views

        args.pictures.mkdir(parents=True, exist_ok=True)
        runs = (
            ("truck", "in", ("10156-1 - LEGO Truck.mpd",)),
            ("crossing", "in", ("6071 - Forestmens Crossing.mpd",)),
            ("tractors", "cross", ("tractor.mpd", "4096 - Micro Wheels - EB Tractor and Trailer.mpd")),
        )
        for key, mode, files in runs:
            inputs = [load_assembly(lib / "models" / f) for f in files]
            rep = vary(inputs[0], inputs[1] if len(inputs) > 1 else None, mode=mode, count=5, seed=0)
            rows = [render_views(a, size=240, title=f"input: {a.name} ({a.n} parts)") for a in inputs]
            for v in rep.variations[:3]:
                t1, t2 = v.cut["s1_types"], v.cut["s2_types"]
                title = f"{v.assembly.name} ({v.cut['level']}, outlined: inserted): {', '.join(f'{t} {n}' for t, n in t1.items())} -> {', '.join(f'{t} {n}' for t, n in t2.items())}"
                rows.append(render_views(v.assembly, size=240, outline=v.swap.inserted, title=title[:140]))
            pics = [Image.open(io.BytesIO(r)) for r in rows]
            sheet = Image.new("RGB", (max(p.width for p in pics), sum(p.height for p in pics)), (242, 244, 247))
            y = 0
            for pic in pics:
                sheet.paste(pic, (0, y))
                y += pic.height
            sheet.quantize(colors=255, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).save(
                args.pictures / f"parts_lego_{key}.png", optimize=True
            )
            print(f"parts_ldraw pictures {key}: {len(rep.variations)} variations -> {args.pictures / f'parts_lego_{key}.png'}", flush=True)


if __name__ == "__main__":
    main()
