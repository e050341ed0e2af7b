"""Parameter maps rendered top-down from the integration mesh (thesis 4.2.2.4, Figs. 4.10-4.12).

The mesh is rasterised on the terrain's own grid (cell centres, row 0 north) like the road
footprints of Bruneton & Neyret: every non-free-fall triangle writes its barycentric
interpolation of the per-vertex attributes into the cells whose centre it covers (pools first,
then ribbons, then branch polygons on top). Free falls are not rendered in the maps (4.2.2.4:
their mesh is animated with a ballistic model instead).

Maps (``(rows, cols)`` arrays unless said):

Float maps are float32 and 0 where dry (read them with ``water``).

* ``water``: the footprint mask; ``surface``: water height; ``kind``: part kind per cell
  (-1 dry, else an index of :data:`~smartshapes.waterfalls.mesh.PART_KINDS`); ``type``: waterfall
  type per cell (-1 dry);
* ``foam``, ``rocks``, ``waves``: Table 4.1 values as grey levels, then filtered at type
  transitions by a masked (normalised) Gaussian of ``params.filter_cells`` (constant within
  one type, so only transitions change); in pools, the foam, rocks and waves of each inflow's
  type fade from the inflow point with a Gaussian of twice the inflow width;
* ``particles``: the Particles column of Table 4.1, rendered the same way, and also under the
  top view of every free fall (its footprint from the lip to the foot, where the splash
  particles fly; the only map that is not zero on those dry cells: only falls have a non-zero
  Particles value). It is filtered like the others, over the water cells and the fall
  footprints. The emitters themselves are
  :attr:`IntegrationMesh.emitters <smartshapes.waterfalls.mesh.IntegrationMesh>`;
* ``speed``: ``(2, rows, cols)`` top-view velocity in m/s:
  contacts by Eq. 4.7 (``delta_c (1 - |x - c| / |b - c|)``, exactly the linear interpolation of
  the ribbon's centre and bank vertices along a cross-section), branches by Eqs. 4.8-4.9 (the
  constraint points ``p_i`` are the centres of the ribbon ends around the branch with their
  velocities; each factor of Eq. 4.9 is clamped at 0 so that weights stay non-negative, with
  Shepard inverse-square weights where every product vanishes), pools by
  ``params.fluid_steps`` steps of Stam's stable fluids (1999) on the pool's cells, the inflow
  and outflow velocities imposed where the arcs meet the pool;
* ``halfwidth``, ``depth``: riverbed half width and depth ``zeta`` (of the segment, or the pool);
* ``coverage``: the fraction of each cell under the water's top view (``k x k`` samples per cell,
  :func:`samples_per_cell`): water narrower than a cell covers the cells it crosses by the
  fraction it covers, without any clamp of its width to a number of cells. A cell is a
  ``water`` cell when its centre is under the water (a stream narrower than a cell is water
  in the cells whose centre it passes); the fringe cells that a shore or a sub-cell stream
  only touches keep their coverage and stay dry;
* ``bed``: the mean depth of the riverbed below the surface over each water cell, the
  triangular section of Fig. 4.7 (``zeta`` times the mesh's ``section``) integrated over the
  cell's wet samples and divided by all of them; on pools the amplitude of the carved
  profile (``WaterfallNetwork.pool_bed``), which the terrain draws from the distance to the
  shore.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numba as nb
import numpy as np

from smartshapes.waterfalls.classification import APPEARANCE, POOL_TYPE
from smartshapes.waterfalls.distance import scratch
from smartshapes.waterfalls.mesh import PART_KINDS, IntegrationMesh
from smartshapes.waterfalls.network import WaterfallNetwork

__all__ = ["ParameterMaps", "rasterize_mesh", "rasterize_falls", "build_maps", "stable_fluid", "masked_gaussian", "masked_blur", "CHANNELS"]

#: interpolated channels, in order
CHANNELS = ("surface", "vx", "vy", "foam", "rocks", "waves", "particles", "halfwidth", "depth", "flow")


@nb.njit(cache=True)
def _sample_span(A0, Ay, Ax, B0, By, Bx, C0, Cy, Cx, y, c, k):
    """First and last sample column (0..k-1) of cell column ``c`` inside the triangle at height ``y``.

    The barycentric weights are linear in x along the sample row: each of ``w >= -1e-9`` is a
    half-line, their intersection an interval (empty: first > last)."""
    xlo = -np.inf
    xhi = np.inf
    for W0, Wy, Wx in ((A0, Ay, Ax), (B0, By, Bx), (C0, Cy, Cx)):
        cst = W0 + Wy * y + 1e-9
        if Wx > 0.0:
            xlo = max(xlo, -cst / Wx)
        elif Wx < 0.0:
            xhi = min(xhi, -cst / Wx)
        elif cst < 0.0:
            return 1, 0
    # sample sj sits at x = c - 0.5 + (sj + 0.5) / k
    j0 = 0 if xlo == -np.inf else max(0, int(np.ceil((xlo - c + 0.5) * k - 0.5 - 1e-12)))
    j1 = k - 1 if xhi == np.inf else min(k - 1, int(np.floor((xhi - c + 0.5) * k - 0.5 + 1e-12)))
    return j0, j1


@nb.njit(cache=True)
def _raster_cov(tri, vals, bedv, ftype, fpart, fkind, r0, r1, c0, c1, k, out, type_map, part_map, kind_map, bits, centre, vol, mark):
    """Scan-convert triangles (F, 3, 2) with k x k samples per cell (fractional coverage).

    ``bits`` (h * w,) uint64 gets one bit per covered sample (the union over all triangles, so
    overlapping parts are not counted twice); ``vol`` (h * w,) the sum over newly covered
    samples of the interpolated ``bedv`` (riverbed depth x section), divided by ``k^2`` by the
    caller. Each sample row of a cell is one interval of the triangle (:func:`_sample_span`),
    so a cell costs ``k`` interval tests, not ``k^2`` point tests. The channels ``out`` take the
    barycentric interpolation at the cell centre: of the last triangle covering the centre, else
    (the centre is dry: a sub-cell stream, or a border cell) of the last triangle covering any
    sample, its weights clamped to the triangle. ``mark`` (h * w,) uint8 (zero on entry) marks
    the cells some sample of which is covered; returns their flat window indices, in the order
    first covered.
    """
    K = vals.shape[2]
    w = c1 - c0
    inv = 1.0 / k
    touched = np.empty(1024, dtype=np.int64)
    m = 0
    for f in range(tri.shape[0]):
        ra, ca = tri[f, 0, 0], tri[f, 0, 1]
        rb, cb = tri[f, 1, 0], tri[f, 1, 1]
        rc, cc = tri[f, 2, 0], tri[f, 2, 1]
        den = (rb - ra) * (cc - ca) - (cb - ca) * (rc - ra)
        if abs(den) < 1e-14:
            continue
        # wb = ((y - ra)(cc - ca) - (x - ca)(rc - ra)) / den, wc = ((rb - ra)(x - ca) - (cb - ca)(y - ra)) / den
        By, Bx, B0 = (cc - ca) / den, -(rc - ra) / den, (-ra * (cc - ca) + ca * (rc - ra)) / den
        Cy, Cx, C0 = -(cb - ca) / den, (rb - ra) / den, (-(rb - ra) * ca + (cb - ca) * ra) / den
        Ay, Ax, A0 = -By - Cy, -Bx - Cx, 1.0 - B0 - C0
        g0, g1, g2 = bedv[f, 0], bedv[f, 1], bedv[f, 2]
        rlo = max(int(np.floor(min(ra, rb, rc) + 0.5)), r0)
        rhi = min(int(np.floor(max(ra, rb, rc) + 0.5)), r1 - 1)
        clo = max(int(np.floor(min(ca, cb, cc) + 0.5)), c0)
        chi = min(int(np.floor(max(ca, cb, cc) + 0.5)), c1 - 1)
        for r in range(rlo, rhi + 1):
            for c in range(clo, chi + 1):
                i = r - r0
                j = c - c0
                q = i * w + j
                new = np.uint64(0)
                got = False
                acc = 0.0
                old = bits[q]
                for si in range(k):
                    y = r - 0.5 + (si + 0.5) * inv
                    j0, j1 = _sample_span(A0, Ay, Ax, B0, By, Bx, C0, Cy, Cx, y, c, k)
                    if j0 > j1:
                        continue
                    got = True
                    for sj in range(j0, j1 + 1):
                        bit = np.uint64(1) << np.uint64(si * k + sj)
                        if (old & bit) == 0 and (new & bit) == 0:
                            new |= bit
                            x = c - 0.5 + (sj + 0.5) * inv
                            wb = B0 + By * y + Bx * x
                            wc = C0 + Cy * y + Cx * x
                            acc += (1.0 - wb - wc) * g0 + wb * g1 + wc * g2
                if not got:
                    continue
                bits[q] = old | new
                vol[q] += acc
                if mark[q] == 0:
                    mark[q] = 1
                    if m == touched.size:
                        t2 = np.empty(2 * m, dtype=np.int64)
                        t2[:m] = touched
                        touched = t2
                    touched[m] = q
                    m += 1
                wb = ((r - ra) * (cc - ca) - (c - ca) * (rc - ra)) / den
                wc = ((rb - ra) * (c - ca) - (cb - ca) * (r - ra)) / den
                wa = 1.0 - wb - wc
                inside = wa >= -1e-9 and wb >= -1e-9 and wc >= -1e-9
                if not inside:
                    if centre[i, j]:
                        continue
                    wa = max(wa, 0.0)
                    wb = max(wb, 0.0)
                    wc = max(wc, 0.0)
                    t = wa + wb + wc
                    wa /= t
                    wb /= t
                    wc /= t
                else:
                    centre[i, j] = True
                for qq in range(K):
                    out[qq, i, j] = wa * vals[f, 0, qq] + wb * vals[f, 1, qq] + wc * vals[f, 2, qq]
                if wa >= wb and wa >= wc:
                    type_map[i, j] = ftype[f, 0]
                elif wb >= wc:
                    type_map[i, j] = ftype[f, 1]
                else:
                    type_map[i, j] = ftype[f, 2]
                part_map[i, j] = fpart[f]
                kind_map[i, j] = fkind[f]
    return touched[:m]


def samples_per_cell(mesh: IntegrationMesh, cell: float) -> int:
    """Samples per cell side for the coverage: 2 when every ribbon is at least 4 cells wide, 4
    down to one cell, 8 for narrower water (8 x 8 = 64 samples, one bit each)."""
    hw = mesh.attributes.get("halfwidth")
    if hw is None or hw.size == 0:
        return 2
    kinds = np.array([k for _, k in mesh.parts] or ["contact"])
    ids = np.unique(mesh.faces[kinds[mesh.face_part] == "contact"]) if mesh.faces.size else np.zeros(0, np.int64)
    w = 2.0 * float(hw[ids].min()) if ids.size else 4.0 * cell
    return 2 if w >= 4.0 * cell else (4 if w >= cell else 8)


@nb.njit(cache=True)
def _raster(tri, vals, ftype, fpart, fkind, rows, cols, r0, r1, c0, c1, out, type_map, part_map, kind_map):
    """Scan-convert triangles (F, 3, 2) in fractional (row, col) coordinates over a window."""
    K = vals.shape[2]
    for f in range(tri.shape[0]):
        ra, ca = tri[f, 0, 0], tri[f, 0, 1]
        rb, cb = tri[f, 1, 0], tri[f, 1, 1]
        rc, cc = tri[f, 2, 0], tri[f, 2, 1]
        den = (rb - ra) * (cc - ca) - (cb - ca) * (rc - ra)
        if abs(den) < 1e-14:
            continue
        rlo = max(int(np.ceil(min(ra, rb, rc) - 1e-9)), r0)
        rhi = min(int(np.floor(max(ra, rb, rc) + 1e-9)), r1 - 1)
        clo = max(int(np.ceil(min(ca, cb, cc) - 1e-9)), c0)
        chi = min(int(np.floor(max(ca, cb, cc) + 1e-9)), c1 - 1)
        for r in range(rlo, rhi + 1):
            for c in range(clo, chi + 1):
                wb = ((r - ra) * (cc - ca) - (c - ca) * (rc - ra)) / den
                wc = ((rb - ra) * (c - ca) - (cb - ca) * (r - ra)) / den
                wa = 1.0 - wb - wc
                if wa < -1e-9 or wb < -1e-9 or wc < -1e-9:
                    continue
                for k in range(K):
                    out[k, r - r0, c - c0] = wa * vals[f, 0, k] + wb * vals[f, 1, k] + wc * vals[f, 2, k]
                if wa >= wb and wa >= wc:
                    type_map[r - r0, c - c0] = ftype[f, 0]
                elif wb >= wc:
                    type_map[r - r0, c - c0] = ftype[f, 1]
                else:
                    type_map[r - r0, c - c0] = ftype[f, 2]
                part_map[r - r0, c - c0] = fpart[f]
                kind_map[r - r0, c - c0] = fkind[f]


def rasterize_mesh(
    mesh: IntegrationMesh, terrain, *, window: tuple[int, int, int, int] | None = None, samples: int | None = None
) -> dict[str, np.ndarray]:
    """Rasterise the non-fall parts of M on the terrain grid (or a window ``(r0, r1, c0, c1)`` of it).

    Each cell is sampled ``samples x samples`` times (default :func:`samples_per_cell`), so water
    narrower than a cell still covers the cells it crosses, by the fraction it covers.

    Returns the :data:`CHANNELS` as (h, w) float32 arrays (0 where dry), ``coverage`` (h, w)
    float32 in [0, 1] (fraction of the cell's samples under the water), ``bed`` (h, w) float32
    (the cell's mean riverbed depth below the surface: ``depth * section`` averaged over the
    whole cell, 0 on its dry part; pools give 0 here, see :mod:`.terrain`), ``centre`` (h, w)
    bool (the cell centre is under the water) plus ``type``, ``part`` and ``kind`` (h, w) int32
    arrays (-1 where no sample is wet), ``touched`` the flat window indices of the cells some
    sample of which is wet and ``channels`` the (K, h, w) array the :data:`CHANNELS` are views of.
    """
    rows, cols = terrain.shape
    r0, r1, c0, c1 = window if window is not None else (0, rows, 0, cols)
    h, w = r1 - r0, c1 - c0
    out = np.zeros((len(CHANNELS), h, w), dtype=np.float32)  # calloc: only covered cells are touched
    type_map = np.full((h, w), -1, dtype=np.int32)
    part_map = np.full((h, w), -1, dtype=np.int32)
    kind_map = np.full((h, w), -1, dtype=np.int32)
    centre = np.zeros((h, w), dtype=np.bool_)
    coverage = np.zeros((h, w), dtype=np.float32)
    bed = np.zeros((h, w), dtype=np.float32)
    touched = np.zeros(0, dtype=np.int64)
    k = int(samples) if samples is not None else samples_per_cell(mesh, terrain.cell)
    if mesh.faces.size:
        kinds = np.array([PART_KINDS.index(kk) for _, kk in mesh.parts])
        fkind = kinds[mesh.face_part]
        sel = fkind != PART_KINDS.index("free_fall")
        order = np.argsort(np.select([fkind == 2, fkind == 0, fkind == 1], [0, 1, 2], 3)[sel], kind="stable")
        F = mesh.faces[sel][order]
        V = mesh.vertices
        row, col = terrain.hm.world_to_index(V[:, 0], V[:, 1])
        tri = np.stack([row[F], col[F]], axis=-1)
        a = mesh.attributes
        per_vertex = np.column_stack(
            [
                V[:, 2],
                a["velocity"][:, 0],
                a["velocity"][:, 1],
                a["foam"],
                a["rocks"],
                a["waves"],
                _particles(mesh),
                a["halfwidth"],
                a["depth"],
                a["flow"],
            ]
        )
        sec = a.get("section")
        bedv = (a["depth"] * (sec if sec is not None else 0.0))[F]
        # work arrays kept between calls, returned all zero (a fresh full-grid array costs more
        # than the covered cells' work)
        bits = scratch("raster_bits", h * w, np.uint64)
        vol = scratch("raster_vol", h * w, np.float64)
        mark = scratch("raster_mark", h * w, np.uint8)
        touched = _raster_cov(
            tri,
            per_vertex[F],
            np.ascontiguousarray(bedv),
            a["type"][F].astype(np.int32),
            mesh.face_part[sel][order].astype(np.int32),
            fkind[sel][order].astype(np.int32),
            r0,
            r1,
            c0,
            c1,
            k,
            out,
            type_map,
            part_map,
            kind_map,
            bits,
            centre,
            vol,
            mark,
        )
        coverage.reshape(-1)[touched] = np.bitwise_count(bits[touched]) / float(k * k)
        bed.reshape(-1)[touched] = vol[touched] / float(k * k)
        bits[touched] = 0
        vol[touched] = 0.0
        mark[touched] = 0
    res = {name: out[q] for q, name in enumerate(CHANNELS)}
    res.update(type=type_map, part=part_map, kind=kind_map, coverage=coverage, bed=bed, centre=centre, touched=touched, channels=out)
    return res


def _particles(mesh: IntegrationMesh) -> np.ndarray:
    """Per-vertex Particles value (Table 4.1), from the attribute or, when absent, from the type."""
    p = mesh.attributes.get("particles")
    if p is not None:
        return p
    t = np.asarray(mesh.attributes["type"], dtype=np.int64)
    return APPEARANCE[np.clip(t, 0, POOL_TYPE), 3]


def _index_box(mesh: IntegrationMesh, terrain, ids: np.ndarray, window) -> tuple[int, int, int, int] | None:
    """Window-local cell box (r0, r1, c0, c1) around some vertices, None when it misses the window."""
    r0, r1, c0, c1 = window
    row, col = terrain.hm.world_to_index(mesh.vertices[ids, 0], mesh.vertices[ids, 1])
    a0, a1 = max(int(np.floor(row.min())), r0), min(int(np.ceil(row.max())) + 1, r1)
    b0, b1 = max(int(np.floor(col.min())), c0), min(int(np.ceil(col.max())) + 1, c1)
    if a0 >= a1 or b0 >= b1:
        return None
    return a0 - r0, a1 - r0, b0 - c0, b1 - c0


def _fall_raster(mesh: IntegrationMesh, terrain, window) -> tuple[tuple[int, int, int, int] | None, np.ndarray, np.ndarray]:
    """(box, particles, footprint) of the free falls on the window-local cell box around them."""
    empty = (None, np.zeros((0, 0), np.float32), np.zeros((0, 0), bool))
    if not mesh.faces.size:
        return empty
    sel = mesh.part_faces("free_fall")
    if not sel.any():
        return empty
    F = mesh.faces[sel]
    box = _index_box(mesh, terrain, np.unique(F), window)
    if box is None:
        return empty
    rows, cols = terrain.shape
    r0, _, c0, _ = window
    a0, a1, b0, b1 = box[0] + r0, box[1] + r0, box[2] + c0, box[3] + c0
    V = mesh.vertices
    row, col = terrain.hm.world_to_index(V[:, 0], V[:, 1])
    tri = np.stack([row[F], col[F]], axis=-1)
    sh = (a1 - a0, b1 - b0)
    out = np.zeros((1,) + sh, dtype=np.float32)
    part = np.full(sh, -1, dtype=np.int32)
    nf = F.shape[0]
    z = np.zeros(nf, np.int32)
    _raster(
        tri,
        _particles(mesh)[F][:, :, None],
        np.zeros((nf, 3), np.int32),
        z,
        z,
        rows,
        cols,
        a0,
        a1,
        b0,
        b1,
        out,
        np.empty(sh, np.int32),
        part,
        np.empty(sh, np.int32),
    )
    return box, out[0], part >= 0


def rasterize_falls(mesh: IntegrationMesh, terrain, *, window: tuple[int, int, int, int] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Top view of the free-fall parts of M: their Particles value (h, w) float32 and footprint (h, w) bool.

    Cells whose centre the top view of a fall triangle covers take the barycentric
    interpolation of its vertices' ``particles``; a vertical fall has no footprint.
    """
    rows, cols = terrain.shape
    window = window if window is not None else (0, rows, 0, cols)
    vals = np.zeros((window[1] - window[0], window[3] - window[2]), dtype=np.float32)
    mask = np.zeros(vals.shape, dtype=bool)
    box, fv, fm = _fall_raster(mesh, terrain, window)
    if box is not None:
        vals[box[0] : box[1], box[2] : box[3]] = fv
        mask[box[0] : box[1], box[2] : box[3]] = fm
    return vals, mask


@nb.njit(cache=True)
def _masked_blur_cells(vals, mask, cells_r, cells_c, radius, wts, out):
    """Normalised blur of several channels at the listed cells, over mask cells only."""
    K = vals.shape[0]
    rows, cols = mask.shape
    acc = np.empty(K)
    for n in range(cells_r.size):
        r = cells_r[n]
        c = cells_c[n]
        for k in range(K):
            acc[k] = 0.0
        ws = 0.0
        for dr in range(-radius, radius + 1):
            rr = r + dr
            if rr < 0 or rr >= rows:
                continue
            wr = wts[abs(dr)]
            for dc in range(-radius, radius + 1):
                cc = c + dc
                if cc < 0 or cc >= cols or not mask[rr, cc]:
                    continue
                wgt = wr * wts[abs(dc)]
                ws += wgt
                for k in range(K):
                    acc[k] += wgt * vals[k, rr, cc]
        for k in range(K):
            out[k, n] = acc[k] / ws if ws > 0 else vals[k, r, c]


def masked_blur(channels: np.ndarray, mask: np.ndarray, sigma: float) -> np.ndarray:
    """:func:`masked_gaussian` of several channels (K, h, w) at once, computed on ``mask`` cells only.

    Cells whose whole window holds one value per channel keep it exactly, so only type
    transitions change. Returns a copy, unchanged outside ``mask``.
    """
    out = np.array(channels, dtype=np.float32, copy=True)
    blur_in_place(out, mask, np.flatnonzero(mask), sigma)
    return out


@nb.njit(cache=True)
def _near_transitions_cells(vals, mask, wi, radius, mark):
    """The mask cells within ``radius`` of a change of value (only those can change under the
    filter: the filter of a constant is that constant), looking at the mask cells ``wi`` (flat)
    only; ``mark`` (h * w,) uint8 zero on entry. Returns the marked cells (flat)."""
    K = vals.shape[0]
    rows, cols = mask.shape
    out = np.empty(max(wi.size, 16), dtype=np.int64)
    m = 0
    for n in range(wi.size):
        r = wi[n] // cols
        c = wi[n] - r * cols
        edge = False
        for dr, dc in ((1, 0), (0, 1)):
            rr = r + dr
            cc = c + dc
            if rr < rows and cc < cols and mask[rr, cc]:
                for k in range(K):
                    if vals[k, rr, cc] != vals[k, r, c]:
                        edge = True
                        break
            if edge:
                break
        if not edge:
            continue
        for rr in range(max(r - radius, 0), min(r + radius + 2, rows)):
            for cc in range(max(c - radius, 0), min(c + radius + 2, cols)):
                q = rr * cols + cc
                if mask[rr, cc] and mark[q] == 0:
                    mark[q] = 1
                    if m == out.size:
                        o2 = np.empty(2 * m, dtype=np.int64)
                        o2[:m] = out
                        out = o2
                    out[m] = q
                    m += 1
    return out[:m]


def blur_in_place(ch: np.ndarray, mask: np.ndarray, cells: np.ndarray, sigma: float) -> None:
    """:func:`masked_blur` of channels (K, h, w) float32 in place (a view is fine), its work on the
    listed mask cells (flat indices) only."""
    if sigma <= 0 or cells.size == 0:
        return
    radius = max(1, int(np.ceil(3.0 * sigma)))
    wts = np.exp(-0.5 * (np.arange(radius + 1) / sigma) ** 2)
    m = np.ascontiguousarray(mask, dtype=np.bool_)
    mark = scratch("blur_mark", mask.size, np.uint8)
    hit = _near_transitions_cells(ch, m, np.asarray(cells, dtype=np.int64), radius, mark)
    mark[hit] = 0
    rr, cc = np.divmod(hit, mask.shape[1])
    res = np.empty((ch.shape[0], hit.size))
    _masked_blur_cells(ch, m, rr, cc, radius, wts, res)
    ch[:, rr, cc] = res


def masked_gaussian(values: np.ndarray, mask: np.ndarray, sigma: float) -> np.ndarray:
    """Normalised Gaussian filtering of ``values`` over ``mask`` cells only: (h, w) (NaN outside)."""
    from scipy.ndimage import gaussian_filter

    if sigma <= 0:
        return np.where(mask, values, np.nan)
    m = mask.astype(np.float64)
    num = gaussian_filter(np.where(mask, values, 0.0), sigma, mode="nearest", truncate=3.0)
    den = gaussian_filter(m, sigma, mode="nearest", truncate=3.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(mask, num / np.maximum(den, 1e-12), np.nan)


# --------------------------------------------------------------------------------------------
# Stable fluids (Stam 1999) on a masked grid
# --------------------------------------------------------------------------------------------


@nb.njit(cache=True)
def _advect(q, u, v, mask, dt, out):
    h, w = q.shape
    for i in range(h):
        for j in range(w):
            if not mask[i, j]:
                out[i, j] = 0.0
                continue
            # u is the velocity along columns (x), v along rows (down = south)
            y = i - dt * v[i, j]
            x = j - dt * u[i, j]
            y = min(max(y, 0.0), h - 1.0)
            x = min(max(x, 0.0), w - 1.0)
            i0 = min(int(y), h - 2) if h > 1 else 0
            j0 = min(int(x), w - 2) if w > 1 else 0
            fy = y - i0
            fx = x - j0
            s = 0.0
            ws = 0.0
            for di in range(2):
                for dj in range(2):
                    ii = min(i0 + di, h - 1)
                    jj = min(j0 + dj, w - 1)
                    if mask[ii, jj]:
                        wt = (fy if di else 1 - fy) * (fx if dj else 1 - fx)
                        s += wt * q[ii, jj]
                        ws += wt
            out[i, j] = s / ws if ws > 1e-12 else q[i, j]


@nb.njit(cache=True)
def _project(u, v, mask, iters):
    h, w = u.shape
    div = np.zeros((h, w))
    p = np.zeros((h, w))
    for i in range(h):
        for j in range(w):
            if not mask[i, j]:
                continue
            # walls reflect the normal component (Stam's set_bnd), so no flow crosses them
            ue = u[i, j + 1] if j + 1 < w and mask[i, j + 1] else -u[i, j]
            uw = u[i, j - 1] if j > 0 and mask[i, j - 1] else -u[i, j]
            vs = v[i + 1, j] if i + 1 < h and mask[i + 1, j] else -v[i, j]
            vn = v[i - 1, j] if i > 0 and mask[i - 1, j] else -v[i, j]
            div[i, j] = 0.5 * (ue - uw + vs - vn)
    for _ in range(iters):
        for color in range(2):
            for i in range(h):
                for j in range((i + color) % 2, w, 2):
                    if not mask[i, j]:
                        continue
                    s = 0.0
                    n = 0
                    if i > 0 and mask[i - 1, j]:
                        s += p[i - 1, j]
                        n += 1
                    if i + 1 < h and mask[i + 1, j]:
                        s += p[i + 1, j]
                        n += 1
                    if j > 0 and mask[i, j - 1]:
                        s += p[i, j - 1]
                        n += 1
                    if j + 1 < w and mask[i, j + 1]:
                        s += p[i, j + 1]
                        n += 1
                    if n > 0:
                        p[i, j] = (s - div[i, j]) / n
    for i in range(h):
        for j in range(w):
            if not mask[i, j]:
                u[i, j] = 0.0
                v[i, j] = 0.0
                continue
            pe = p[i, j + 1] if j + 1 < w and mask[i, j + 1] else p[i, j]
            pw = p[i, j - 1] if j > 0 and mask[i, j - 1] else p[i, j]
            ps = p[i + 1, j] if i + 1 < h and mask[i + 1, j] else p[i, j]
            pn = p[i - 1, j] if i > 0 and mask[i - 1, j] else p[i, j]
            u[i, j] -= 0.5 * (pe - pw)
            v[i, j] -= 0.5 * (ps - pn)


def stable_fluid(
    mask: np.ndarray, forced: np.ndarray, forced_vel: np.ndarray, *, steps: int = 20, cell: float = 1.0, pressure_iters: int = 30
) -> np.ndarray:
    """Top-view velocity (2, h, w) (m/s, x east / y north) after ``steps`` stable-fluid steps.

    Parameters
    ----------
    mask : (h, w) bool
        Fluid cells (row 0 north); walls elsewhere.
    forced : (h, w) bool
        Cells whose velocity is imposed every step (inflows and outflows).
    forced_vel : (2, h, w) float
        Imposed top-view velocity (m/s, x east, y north) on ``forced`` cells.
    steps : int
        Fixed number of steps (advection, then pressure projection, Stam 1999).
    cell : float
        Cell size in metres.
    """
    mask = np.ascontiguousarray(mask, dtype=np.bool_)
    u = np.zeros(mask.shape)  # cells per second along columns (east)
    v = np.zeros(mask.shape)  # cells per second along rows (south)
    fu = forced_vel[0] / cell
    fv = -forced_vel[1] / cell
    vmax = float(np.nanmax(np.hypot(fu, fv)[forced])) if forced.any() else 0.0
    dt = 0.8 / vmax if vmax > 0 else 1.0  # at most 0.8 cell per step
    tu = np.empty_like(u)
    tv = np.empty_like(v)
    for _ in range(max(int(steps), 0)):
        u[forced] = fu[forced]
        v[forced] = fv[forced]
        _advect(u, u, v, mask, dt, tu)
        _advect(v, u, v, mask, dt, tv)
        u[...] = tu
        v[...] = tv
        _project(u, v, mask, pressure_iters)
    u[forced] = fu[forced]
    v[forced] = fv[forced]
    return np.stack([u * cell, -v * cell])


# --------------------------------------------------------------------------------------------
# All maps
# --------------------------------------------------------------------------------------------


@dataclass
class ParameterMaps:
    """The maps of :func:`build_maps` (see the module docstring); ``window`` is (r0, r1, c0, c1)."""

    water: np.ndarray
    surface: np.ndarray
    kind: np.ndarray
    type: np.ndarray
    part: np.ndarray
    foam: np.ndarray
    rocks: np.ndarray
    waves: np.ndarray
    particles: np.ndarray
    speed: np.ndarray
    halfwidth: np.ndarray
    depth: np.ndarray
    coverage: np.ndarray
    bed: np.ndarray
    window: tuple[int, int, int, int]
    timings: dict = field(default_factory=dict)

    def as_dict(self) -> dict[str, np.ndarray]:
        return {
            k: getattr(self, k)
            for k in (
                "water",
                "surface",
                "kind",
                "type",
                "part",
                "foam",
                "rocks",
                "waves",
                "particles",
                "speed",
                "halfwidth",
                "depth",
                "coverage",
                "bed",
            )
        }


def _branch_speed(mesh: IntegrationMesh, W: WaterfallNetwork, ras: dict, terrain, window, groups: dict) -> None:
    """Eqs. 4.8-4.9 inside each branch polygon (writes ras['vx'], ras['vy'])."""
    r0, _, c0, _ = window
    xs, ys = terrain.hm.cell_centers()
    for pi, (name, kind) in enumerate(mesh.parts):
        if kind != "branch" or pi not in groups:
            continue
        rr, cc = groups[pi]
        ids = np.unique(mesh.faces[mesh.face_part == pi])
        moving = ids[np.linalg.norm(mesh.attributes["velocity"][ids], axis=1) > 0]  # ribbon-end centres
        if moving.size == 0:
            continue
        P = mesh.vertices[moving, :2]
        D = mesh.attributes["velocity"][moving]
        X = np.column_stack([xs[cc + c0], ys[rr + r0]])
        dxi = np.linalg.norm(X[:, None, :] - P[None], axis=2)  # (n, k) |x - p_i|
        dij = np.linalg.norm(P[:, None] - P[None], axis=2)  # (k, k)
        k = P.shape[0]
        wt = np.ones((X.shape[0], k))
        for i in range(k):
            for j in range(k):
                if i != j and dij[i, j] > 1e-12:
                    wt[:, i] *= np.maximum(0.0, 1.0 - dxi[:, i] / dij[i, j])  # Eq. 4.9
        tot = wt.sum(axis=1)
        shep = 1.0 / np.maximum(dxi, 1e-9) ** 2
        wt = np.where((tot > 1e-12)[:, None], wt / np.maximum(tot, 1e-300)[:, None], shep / shep.sum(axis=1, keepdims=True))  # Eq. 4.8
        V = wt @ D
        ras["vx"][rr, cc] = V[:, 0]
        ras["vy"][rr, cc] = V[:, 1]


def _pool_inflows(mesh: IntegrationMesh, W: WaterfallNetwork, pool_id: str):
    """(point (2,), velocity (2,), width, type) of each arc entering or leaving a pool."""
    node = f"pool:{pool_id}"
    out = []
    for a in W.arcs.values():
        if node == a.end:
            p = a.xyz[-1]
            d = a.xyz[-1, :2] - a.xyz[-2, :2] if a.kind == "contact" else a.xyz[-1, :2] - a.xyz[0, :2]
            sp = float(a.speed[-1])
            typ = int(a.kappa[-1])
        elif node == a.origin:
            p = a.xyz[0]
            d = a.xyz[1, :2] - a.xyz[0, :2]
            sp = float(a.speed[0])
            typ = int(a.kappa[0])
        else:
            continue
        n = np.linalg.norm(d)
        out.append((p[:2], sp * d / n if n > 1e-12 else np.zeros(2), float(a.width[-1 if node == a.end else 0]), typ, node == a.end))
    return out


def _particles_map(particles: np.ndarray, water: np.ndarray, mesh: IntegrationMesh, terrain, window, sigma: float, boxes: list) -> np.ndarray:
    """The particles map: water values, the fall footprints on top, filtered at transitions.

    Only falls, the parts they touch and the pools they feed (``boxes``) have non-zero
    values, so all the work is on the cell boxes around those parts, grown by twice the
    filter's reach (a constant filters to itself) and merged where they overlap.
    """
    h, w = particles.shape
    g = 2 * max(1, int(np.ceil(3.0 * sigma))) + 2
    grow = lambda b: (max(b[0] - g, 0), min(b[1] + g, h), max(b[2] - g, 0), min(b[3] + g, w))  # noqa: E731
    items = [(grow(b), None) for b in boxes]
    if mesh.faces.size:
        pf = _particles(mesh)
        fk = np.array([k == "free_fall" for _, k in mesh.parts])[mesh.face_part]
        hot = (pf[mesh.faces] > 0).any(axis=1) | fk
        order = np.argsort(mesh.face_part[hot], kind="stable")
        Fh, Ph = mesh.faces[hot][order], mesh.face_part[hot][order]
        for seg in np.split(np.arange(Ph.size), np.flatnonzero(np.diff(Ph)) + 1) if Ph.size else []:
            b = _index_box(mesh, terrain, np.unique(Fh[seg]), window)
            if b is not None:
                items.append((grow(b), Fh[seg] if fk[hot][order][seg[0]] else None))
    merged: list[list] = []  # [box, [fall faces]]
    for b, F in items:
        group = [b, [] if F is None else [F]]
        again = True
        while again:
            again = False
            for m in merged:
                mb = m[0]
                if mb[0] < group[0][1] and group[0][0] < mb[1] and mb[2] < group[0][3] and group[0][2] < mb[3]:
                    group = [(min(mb[0], group[0][0]), max(mb[1], group[0][1]), min(mb[2], group[0][2]), max(mb[3], group[0][3])), m[1] + group[1]]
                    merged.remove(m)
                    again = True
                    break
        merged.append(group)
    rows, cols = terrain.shape
    r0, _, c0, _ = window
    V = mesh.vertices
    row = col = None
    for (a0, a1, b0, b1), falls in merged:
        sub = particles[a0:a1, b0:b1]
        mask = water[a0:a1, b0:b1].copy()
        if falls:
            if row is None:
                row, col = terrain.hm.world_to_index(V[:, 0], V[:, 1])
            F = np.vstack(falls)
            sh = sub.shape
            out = np.zeros((1,) + sh, dtype=np.float32)
            part = np.full(sh, -1, dtype=np.int32)
            z = np.zeros(F.shape[0], np.int32)
            tri = np.stack([row[F], col[F]], axis=-1)  # type: ignore[index]
            _raster(
                tri,
                pf[F][:, :, None],
                np.zeros((F.shape[0], 3), np.int32),
                z,
                z,
                rows,
                cols,
                a0 + r0,
                a1 + r0,
                b0 + c0,
                b1 + c0,
                out,
                np.empty(sh, np.int32),
                part,
                np.empty(sh, np.int32),
            )
            fm = part >= 0
            sub[fm] = np.maximum(sub[fm], out[0][fm])
            mask |= fm
        sub[~mask] = 0.0
        if sigma > 0:
            sub[...] = masked_blur(sub[None], mask, sigma)[0]
    return particles


def build_maps(mesh: IntegrationMesh, W: WaterfallNetwork, terrain, params, *, window: tuple[int, int, int, int] | None = None) -> ParameterMaps:
    """All parameter maps of the scene on the terrain grid (or a window of it).

    Work after the rasterisation is proportional to the water cells, not to the grid.
    """
    rows, cols = terrain.shape
    window = window if window is not None else (0, rows, 0, cols)
    r0, r1, c0, c1 = window
    t0 = time.perf_counter()
    ras = rasterize_mesh(mesh, terrain, window=window)
    wcols = c1 - c0
    touched = ras["touched"]  # every cell some sample of which is wet (all of them have a part)
    ok = terrain.valid[r0:r1, c0:c1].reshape(-1)[touched]
    centre = ras["centre"].reshape(-1)[touched]
    # a water cell: its centre is under the water (the thesis's top-down rendering at cell
    # centres); the fringe cells that a shore or a sub-cell stream only touches keep their
    # coverage but stay dry land (their centre, where the terrain is sampled, is dry); nodata is
    # never water, even under the mesh
    dry = touched[~(centre & ok)]
    for k in ("part", "kind", "type"):
        ras[k].reshape(-1)[dry] = -1
    for k in ("coverage", "bed"):
        ras[k].reshape(-1)[touched[~ok]] = 0.0
    ras["bed"].reshape(-1)[dry] = 0.0  # pools: set below
    wi = np.sort(touched[centre & ok])
    water = np.zeros((r1 - r0, wcols), dtype=bool)
    water.reshape(-1)[wi] = True
    parts = ras["part"].reshape(-1)[wi]
    order = np.argsort(parts, kind="stable")
    bounds = np.flatnonzero(np.diff(parts[order])) + 1
    groups = {}
    for seg in np.split(order, bounds) if order.size else []:
        cells = wi[seg]
        groups[int(parts[seg[0]])] = (cells // wcols, cells % wcols)
    t_raster = time.perf_counter() - t0
    cell = terrain.cell
    xs, ys = terrain.hm.cell_centers()
    xs, ys = xs[c0:c1], ys[r0:r1]
    foam, rocks, waves, particles = ras["foam"], ras["rocks"], ras["waves"], ras["particles"]
    hot_pools = []  # cell boxes of the pools that particles flow into
    t1 = time.perf_counter()
    _branch_speed(mesh, W, ras, terrain, window, groups)
    vx, vy = ras["vx"], ras["vy"]
    for pi, (name, kind) in enumerate(mesh.parts):
        if kind != "pool" or pi not in groups:
            continue
        rr, cc = groups[pi]
        a0, a1 = max(rr.min() - 1, 0), min(rr.max() + 2, r1 - r0)
        b0, b1 = max(cc.min() - 1, 0), min(cc.max() + 2, c1 - c0)
        sub = ras["part"][a0:a1, b0:b1] == pi
        X, Y = np.meshgrid(xs[b0:b1], ys[a0:a1])
        forced = np.zeros(sub.shape, bool)
        fvel = np.zeros((2,) + sub.shape)
        for p, vel, width, typ, incoming in _pool_inflows(mesh, W, name):
            d = np.hypot(X - p[0], Y - p[1])
            near = sub & (d <= max(0.5 * width, 1.5 * cell))
            if not near.any():
                k = np.argmin(np.where(sub, d, np.inf))  # type: ignore[assignment]
                near = np.zeros_like(sub)
                near.flat[k] = True
            forced |= near
            fvel[0][near] = vel[0]
            fvel[1][near] = vel[1]
            if incoming:
                R = 2.0 * max(width, cell)
                g = np.exp(-((d / R) ** 2)) * sub
                app = APPEARANCE[typ]
                for arr, val in ((foam, app[0]), (rocks, app[1]), (waves, app[2]), (particles, app[3])):
                    blk = arr[a0:a1, b0:b1]
                    blk[sub] = np.maximum(blk[sub], (val * g)[sub])
                if app[3] > 0:
                    hot_pools.append((a0, a1, b0, b1))
        if name in W.pool_depth:  # a pool is as deep as its depression everywhere (the fall feet spliced in carry their own)
            ras["depth"][rr, cc] = W.pool_depth[name]
            ras["bed"][rr, cc] = W.pool_bed.get(name, W.pool_depth[name])  # the amplitude of its carved profile
        V = stable_fluid(sub, forced, fvel, steps=params.fluid_steps, cell=cell)  # Stam 1999
        vx[a0:a1, b0:b1][sub] = V[0][sub]
        vy[a0:a1, b0:b1][sub] = V[1][sub]
    t2 = time.perf_counter()
    blur_in_place(ras["channels"][3:6], water, wi, params.filter_cells)  # foam, rocks, waves
    particles = _particles_map(particles, water, mesh, terrain, window, params.filter_cells, hot_pools)
    return ParameterMaps(
        water=water,
        surface=ras["surface"],
        kind=ras["kind"],
        type=ras["type"],
        part=ras["part"],
        foam=foam,
        rocks=rocks,
        waves=waves,
        particles=particles,
        speed=ras["channels"][1:3],  # vx, vy: one (2, h, w) view
        halfwidth=ras["halfwidth"],
        depth=ras["depth"],
        coverage=ras["coverage"],
        bed=ras["bed"],
        window=window,
        timings={"raster": t_raster, "speed": t2 - t1, "maps": time.perf_counter() - t2},
    )
