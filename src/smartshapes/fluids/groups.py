"""Feature groups: several space-time features selected, copied, cut and pasted as one (thesis 4.3.5).

"Objects are space-time features, and they can be selected and grouped by clicking on their shape
at a given frame" -- "Once a feature or a feature group has been copied or cut, its representation
becomes the current input data of further tools." Fig. 4.29 pastes "a complete crown splash" --
the drop, the crown and its droplets, which the aggregation finds as separate features (on the
shared drop splash: the drop, the crown sheet and about 20 droplets) -- as one.

A :class:`FeatureGroup` holds one :class:`~smartshapes.fluids.representation.FeatureRepresentation`
per member, all in **one local frame** (shared ``axes`` and ``origin``: the normal axis is the
area-weighted mean normal of every member's smooth patches, the origin the centre of mass of the
group's earliest frame feature), so a single :class:`~smartshapes.fluids.tools.SpaceTimeTransform`
places, turns, scales and retimes the whole group and the members keep their relative positions
and timing. The members' first frames may differ: member ``m`` starts ``offset(m) =
first_frame(m) - first_frame(group)`` source frames after the group. The group's anchor (the
point pasted at the paste position) is the anchor of the member whose first texture frame comes
first (the largest such member on ties), else of the earliest member.

Time: a paste runs the group's clock, ``u = i / time_scale`` source frames after the group's start
for the ``i``-th target frame, and member ``m`` shows its frame ``u - offset(m)`` (blended between
texture frames like a single feature); fades are on the group's lifetime, so a fade-out fades
the whole splash at its end.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from smartshapes.core.sequence import MeshSequence
from smartshapes.errors import BadInput
from smartshapes.fluids.complex_object import check_same_sequence
from smartshapes.fluids.extraction import FeatureSet, load_frame, open_sequence
from smartshapes.fluids.representation import FeatureRepresentation, _local_frame, open_patches, represent_feature

__all__ = ["FeatureGroup", "copy_group", "feature_ids", "parse_feature_ids"]


@dataclass(eq=False)
class FeatureGroup:
    """Several space-time features as one "current feature" (module docstring).

    Attributes
    ----------
    members : list of FeatureRepresentation, sharing ``axes`` and ``origin``, in the order given
    source : str, where they were copied from (informative)
    fps : float, frame rate of the source (0 if unknown)
    """

    members: list[FeatureRepresentation]
    source: str = ""
    fps: float = 0.0

    def __post_init__(self) -> None:
        if not self.members:
            raise BadInput("a feature group needs at least one feature")
        a, o = self.members[0].axes, self.members[0].origin
        for m in self.members[1:]:
            if not (np.allclose(m.axes, a, atol=1e-9) and np.allclose(m.origin, o, atol=1e-9)):
                raise BadInput("the features of a group must share one local frame (copy them together with copy_group)")

    # --- the parts of the FeatureRepresentation interface a paste uses ---------------------------
    @property
    def axes(self) -> np.ndarray:
        return self.members[0].axes

    @property
    def origin(self) -> np.ndarray:
        return self.members[0].origin

    @property
    def first_frame(self) -> int:
        return min(m.first_frame for m in self.members)

    @property
    def last_frame(self) -> int:
        return max(m.frames[-1].frame for m in self.members)

    def __len__(self) -> int:
        """The group's span in source frames (first frame of any member to the last)."""
        return self.last_frame - self.first_frame + 1

    @property
    def frames(self) -> list:
        """Every member's frames (for the placement's footprint)."""
        return [f for m in self.members for f in m.frames]

    @property
    def kinds(self) -> str:
        return "".join(m.kinds for m in self.members)

    @property
    def feature_ids(self) -> list[int]:
        return [int(m.feature_id) for m in self.members]

    def offsets_in_time(self) -> list[int]:
        """Per member, how many source frames after the group's first frame it starts."""
        g0 = self.first_frame
        return [m.first_frame - g0 for m in self.members]

    def anchor(self) -> np.ndarray:
        """The local point pasted at the paste position (module docstring)."""
        best = None
        for m in self.members:
            k = next((i for i, f in enumerate(m.frames) if f.kind == "texture"), None)
            if k is None:
                continue
            key = (m.frames[k].frame, -sum(f.kind == "texture" for f in m.frames))
            if best is None or key < best[0]:
                best = (key, m)
        if best is not None:
            return best[1].anchor()
        return min(self.members, key=lambda m: m.first_frame).anchor()

    def centres(self) -> np.ndarray:
        """(sum of member lengths, 3) every member's trajectory, local coordinates (for drawing)."""
        return np.concatenate([m.centres() for m in self.members])

    def member(self, feature_id: int) -> FeatureRepresentation:
        """The member copied from source feature ``feature_id``."""
        for m in self.members:
            if int(m.feature_id) == int(feature_id):
                return m
        raise BadInput(f"feature {feature_id} is not in this group (its features are {self.feature_ids})")

    def max_displacements(self) -> np.ndarray:
        return np.concatenate([m.max_displacements() for m in self.members])

    def move_frame(self, k: int, delta) -> None:
        """Trajectory editing (4.3.5) of the group: every member present at group frame ``k`` moves by ``delta`` (local coordinates)."""
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= int(k) < len(self):
            raise BadInput(f"trajectory edit: frame index must be in 0..{len(self) - 1}, got {k!r}")
        src = self.first_frame + int(k)
        for m in self.members:
            if m.first_frame <= src <= m.frames[-1].frame:
                m.move_frame(src - m.first_frame, delta)


def parse_feature_ids(text: str) -> list[int]:
    """``"2,3,7"`` or ``"2-5,9"`` -> ``[2, 3, 7]`` / ``[2, 3, 4, 5, 9]`` (order kept, duplicates dropped)."""
    out: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        try:
            if "-" in part[1:]:
                a, b = part.split("-", 1) if not part.startswith("-") else (part, "")
                lo, hi = int(a), int(b)
                if hi < lo:
                    raise ValueError
                ids = list(range(lo, hi + 1))
            else:
                ids = [int(part)]
        except ValueError:
            raise BadInput(f"--feature: expected ids like 2,3,7 or 2-5, got {text!r}") from None
        out += [i for i in ids if i not in out]
    if not out:
        raise BadInput(f"--feature: no feature id in {text!r}")
    return out


def feature_ids(fs: FeatureSet, ids: Sequence[int]) -> list[int]:
    """Checked, distinct feature ids of ``fs`` (BadInput names the bad one and the valid range)."""
    seen: list[int] = []
    for i in ids:
        fid = fs.feature(i).id
        if fid not in seen:
            seen.append(fid)
    if not seen:
        raise BadInput("a feature group needs at least one feature id")
    return seen


def copy_group(
    seq: MeshSequence | str | os.PathLike,
    fs: FeatureSet,
    ids: Sequence[int],
    *,
    margin: int = 2,
    texture_size: int | None = None,
    fps: float = 0.0,
    up=(0.0, 1.0, 0.0),
) -> FeatureGroup:
    """Copy (4.3.5) a feature group: every feature of ``ids`` represented in one shared local frame.

    Parameters
    ----------
    seq : the source sequence (the one ``fs`` was extracted from)
    fs : FeatureSet
    ids : feature ids (order kept; the first is not special)
    margin, texture_size : as :func:`~smartshapes.fluids.representation.represent_feature`
    up : (3,), the normal axis when no member has an open frame

    Returns
    -------
    FeatureGroup
    """
    seq = open_sequence(seq)
    check_same_sequence(fs, seq)  # the core check feature_set.same_sequence (thesis 3.1.2)
    ids = feature_ids(fs, ids)
    frames_of: dict[int, list] = {}
    for fid in ids:
        rows = []
        for ff in fs.members(fid):
            fr = load_frame(seq, ff.frame)
            rows.append((fr.vertices, fr.faces, ff))
        frames_of[fid] = rows
    # one local frame for the whole group: area-weighted mean normal of every open patch's S'
    patches_of, nsum = {}, np.zeros(3)
    for fid, rows in frames_of.items():
        patches_of[fid], n = open_patches(rows, margin=margin)
        nsum += n
    normal = nsum if np.linalg.norm(nsum) > 1e-12 else np.asarray(up, dtype=np.float64)
    axes = _local_frame(normal)
    first = min(ids, key=lambda f: (fs.feature(f).first_frame, -len(fs.feature(f))))
    origin = np.asarray(frames_of[first][0][2].centroid, dtype=np.float64)
    members = [
        represent_feature(
            frames_of[fid],
            margin=margin,
            texture_size=texture_size,
            source=str(seq.source),
            feature_id=int(fid),
            fps=fps,
            axes=axes,
            origin=origin,
            patches=patches_of[fid],
        )
        for fid in ids
    ]
    return FeatureGroup(members, str(seq.source), float(fps))
