"""Top-down renders of the layers of a waterfall scene (thesis Figs. 4.3 and 4.21), as PNG files.

One image per layer, each drawn over the terrain's hillshade, in the terrain's metric
coordinates (x east, y north):

* ``controllers``: the controller network U (contacts blue, free falls cyan, pools outlined),
  control points as dots;
* ``graph``: the hydraulic graph G, arcs as straight lines whose width is proportional to the
  flow, nodes marked by type (source, well, branch, pool);
* ``types``: the waterfall network W coloured by type (:data:`~smartshapes.waterfalls.export.TYPE_COLORS`),
  implausible segments in red;
* ``carved``: the carved terrain's hillshade with the water mask tinted;
* ``speed``: the speed map (magnitude, with arrows);
* ``foam``: the foam map.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from smartshapes.core.heightmap import Heightmap
from smartshapes.waterfalls.classification import POOL_TYPE, TYPES
from smartshapes.waterfalls.export import TYPE_COLORS

__all__ = ["LAYERS", "render_layers"]

LAYERS = ("controllers", "graph", "types", "carved", "speed", "foam")
_NODE_STYLE = {"source": ("^", "#1b9e77"), "well": ("v", "#7570b3"), "branch": ("o", "#d95f02"), "pool": ("s", "#1f78b4")}


def _hillshade(z: np.ndarray, cell) -> np.ndarray:
    from smartshapes.core.shading import hillshade

    return np.nan_to_num(hillshade(Heightmap(z, cell_size=cell)), nan=0.6)


def render_layers(result, out_dir: str | os.PathLike[str], *, prefix: str = "", dpi: int = 110) -> dict[str, Path]:
    """Write one PNG per layer of :data:`LAYERS` into ``out_dir``; returns ``{layer: path}``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    from smartshapes.core.io import write_bytes_atomic

    out_dir = Path(out_dir)
    T = result.terrain
    hm = T.hm
    ext = hm.extent
    shade = _hillshade(T.z, hm.cell_size)
    carved_shade = _hillshade(result.adaptation.carved, hm.cell_size)
    net = result.corrected.network
    xyz = result.corrected.xyz
    paths: dict[str, Path] = {}

    def figure(title: str):
        w = 6.0
        h = w * (ext[3] - ext[2]) / max(ext[1] - ext[0], 1e-9)
        fig, ax = plt.subplots(figsize=(w, max(2.5, min(h, 9.0))))
        ax.set_title(title, fontsize=10)
        ax.set_xlim(ext[0], ext[1])
        ax.set_ylim(ext[2], ext[3])
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
        return fig, ax

    def save(fig, name: str) -> None:
        import io

        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight", metadata={"Software": None})
        plt.close(fig)
        paths[name] = write_bytes_atomic(out_dir / f"{prefix}{name}.png", buf.getvalue())

    from smartshapes.waterfalls.controllers import cardinal_spline

    # 1. controllers
    fig, ax = figure("Controller network U")
    ax.imshow(shade, cmap="gray", extent=ext, vmin=0, vmax=1)
    for c in net.controllers.values():
        P = np.array([xyz[p][:2] for p in c.points])
        if c.type == "pool":
            Q = net.pool_contour(c.id, xyz)
            ax.fill(Q[:, 0], Q[:, 1], color="#1f78b4", alpha=0.35, lw=1.2, ec="#08306b")
        else:
            pts, _ = cardinal_spline(P, net.params.samples_per_span, tension=net.params.tension)
            ax.plot(pts[:, 0], pts[:, 1], color="#2171b5" if c.type == "contact" else "#00d0ff", lw=1.6)
        ax.plot(P[:, 0], P[:, 1], "o", ms=2.5, color="white", mec="black", mew=0.4)
    ax.legend(
        handles=[
            Line2D([], [], color="#2171b5", label="contact"),
            Line2D([], [], color="#00d0ff", label="free fall"),
            Line2D([], [], color="#1f78b4", lw=6, alpha=0.4, label="pool"),
        ],
        fontsize=7,
        loc="lower right",
    )
    save(fig, "controllers")

    # 2. hydraulic graph
    G = result.graph
    fig, ax = figure("Hydraulic graph G (line width = flow)")
    ax.imshow(shade, cmap="gray", extent=ext, vmin=0, vmax=1, alpha=0.7)
    fmax = max((a.flow for a in G.arcs), default=1.0)
    for a in G.arcs:
        p, q = G.nodes[a.origin].xyz, G.nodes[a.end].xyz
        ax.annotate(
            "",
            xy=(q[0], q[1]),
            xytext=(p[0], p[1]),
            arrowprops=dict(arrowstyle="-|>", lw=0.8 + 5.0 * a.flow / fmax, color="#08519c", shrinkA=3, shrinkB=3),
        )
    for n in G.nodes.values():
        m, col = _NODE_STYLE[n.type]
        ax.plot(n.xyz[0], n.xyz[1], m, color=col, ms=7, mec="black", mew=0.5)
    ax.legend(handles=[Line2D([], [], marker=m, color=c, ls="", label=t) for t, (m, c) in _NODE_STYLE.items()], fontsize=7, loc="lower right")
    save(fig, "graph")

    # 3. types
    W = result.waterfall
    fig, ax = figure("Waterfall types (implausible in red)")
    ax.imshow(shade, cmap="gray", extent=ext, vmin=0, vmax=1, alpha=0.8)
    m = result.maps
    rgba = np.zeros(m.type.shape + (4,))
    wet = m.water & (m.type >= 0)
    rgba[wet, :3] = TYPE_COLORS[np.clip(m.type[wet], 0, POOL_TYPE)] / 255.0
    rgba[wet, 3] = 0.9
    ax.imshow(rgba, extent=ext, interpolation="nearest")
    used = set()
    for a in W.arcs.values():
        P = a.xyz
        if a.kind == "free_fall":
            segs = [(P[0], P[-1], a.kappa[0], a.implausible[0])]
        else:
            segs = [(P[i], P[i + 1], a.kappa[i], a.implausible[i]) for i in range(a.segments)]
        for p, q, k, bad in segs:
            used.add(int(k))
            ax.plot([p[0], q[0]], [p[1], q[1]], color="red" if bad else TYPE_COLORS[k] / 255.0, lw=2.4 if bad else 1.0)
    handles = [Line2D([], [], color=TYPE_COLORS[k] / 255.0, lw=4, label=TYPES[k]) for k in sorted(used)] + [
        Line2D([], [], color=TYPE_COLORS[POOL_TYPE] / 255.0, lw=4, label="pool"),
        Line2D([], [], color="red", lw=2, label="implausible"),
    ]
    ax.legend(handles=handles, fontsize=6, loc="lower right", ncol=2)
    save(fig, "types")

    # 4. carved terrain
    fig, ax = figure("Carved terrain")
    ax.imshow(carved_shade, cmap="gray", extent=ext, vmin=0, vmax=1)
    tint = np.zeros(m.water.shape + (4,))
    tint[m.water] = (0.1, 0.4, 0.9, 0.45)
    ax.imshow(tint, extent=ext, interpolation="nearest")
    save(fig, "carved")

    # 5. speed
    fig, ax = figure("Speed map (m/s)")
    sp = np.hypot(m.speed[0], m.speed[1])
    ax.imshow(shade, cmap="gray", extent=ext, vmin=0, vmax=1, alpha=0.5)
    im = ax.imshow(np.where(m.water, sp, np.nan), extent=ext, cmap="turbo", interpolation="nearest")
    fig.colorbar(im, ax=ax, shrink=0.7)
    rows, cols = sp.shape
    step = max(1, int(max(rows, cols) / 40))
    xs, ys = hm.cell_centers()
    rr, cc = np.mgrid[0:rows:step, 0:cols:step]
    ok = m.water[rr, cc] & (sp[rr, cc] > 0)
    vmax = float(sp[m.water].max()) if m.water.any() and sp.max() > 0 else 1.0
    arrow = step * float(np.mean(hm.cell_size))  # the fastest water gets an arrow one sample step long
    ax.quiver(
        xs[cc[ok]],
        ys[rr[ok]],
        m.speed[0][rr[ok], cc[ok]],
        m.speed[1][rr[ok], cc[ok]],
        color="white",
        angles="xy",
        scale_units="xy",
        scale=vmax / arrow,
        width=0.003,
    )
    save(fig, "speed")

    # 6. foam
    fig, ax = figure("Foam map (Table 4.1, filtered at transitions)")
    ax.imshow(shade, cmap="gray", extent=ext, vmin=0, vmax=1, alpha=0.5)
    im = ax.imshow(np.where(m.water, m.foam, np.nan), extent=ext, cmap="Blues_r", vmin=0, vmax=1, interpolation="nearest")
    fig.colorbar(im, ax=ax, shrink=0.7)
    save(fig, "foam")
    return paths
