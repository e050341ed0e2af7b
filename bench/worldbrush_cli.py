"""A CLI paste of ~10k elements over 6 types, start-up included (issue 14: <= 2 s wall).

Run: ``PYTHONPATH=src python bench/worldbrush_cli.py DIR`` writes ``DIR/exemplar.json`` (the
multitype Thomas exemplar, :func:`smartshapes.worldbrush.patterns.multitype_thomas`: ~1,900
points over 6 clustered, segregated types on 100 x 100 m), learns its color into
``DIR/palette.json`` (pipette + calibration, done once, not timed) and prints the command to time::

    farm-bench -n 5 -- smartshapes worldbrush paste DIR/empty.json --palette DIR/palette.json \\
        --color thomas6 --rect 0,0,230,230 -o DIR/out.json

(with ``PYTHONPATH=src``), which paints about 10,000 elements of 6 types. The figure to quote
is farm-bench's median wall time; it includes Python's start-up, the imports and the numba
kernels' cache loading.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from smartshapes.worldbrush import Palette, World, pipette, rect_zone, save_palette, save_world  # noqa: E402
from smartshapes.worldbrush.patterns import multitype_thomas  # noqa: E402


def main() -> None:
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    d = Path(sys.argv[1])
    d.mkdir(parents=True, exist_ok=True)
    ex = multitype_thomas(np.random.default_rng(2024))
    save_world(ex, d / "exemplar.json")
    save_world(World((0, 230, 0, 230), ex.types), d / "empty.json")
    t0 = time.perf_counter()
    color = pipette(ex, rect_zone(0, 0, 100, 100), "thomas6").calibrated(rng=np.random.default_rng(0))
    save_palette(Palette([color]), d / "palette.json")
    n = sum(color.intensity.values()) * 230 * 230
    print(f"# calibrated in {time.perf_counter() - t0:.1f} s; the paste paints ~{n:.0f} elements over {len(color.types)} types")
    print(
        f"farm-bench -n 5 -- smartshapes worldbrush paste {d}/empty.json --palette {d}/palette.json --color thomas6 --rect 0,0,230,230 -o {d}/out.json"
    )


if __name__ == "__main__":
    main()
