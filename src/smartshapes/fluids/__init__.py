"""Fluid sculpting: space-time features of liquid animations, copied, edited and pasted (thesis 4.3).

Input: a liquid animation as a sequence of triangle meshes with no vertex correspondence and any
topology changes (a folder of numbered OBJ / PLY / NPZ frames, :class:`~smartshapes.core.sequence.MeshSequence`).

Pipeline (thesis Fig. 4.23)
---------------------------
1. detection (4.3.3.2, :mod:`.detection`): curvature (Eq. 4.18), diffusion (4.19), threshold (4.20),
   morphology (4.10-4.17), paint -> regions ``R^t``;
2. segmentation (4.3.3.3, :mod:`.segmentation`): connected components -> frame features (4.21);
3. aggregation (4.3.3.4, :mod:`.aggregation`): costs (4.22), threshold, path cover (Algorithm 3)
   -> space-time features. :func:`extract_features` runs all three over a sequence in parallel;
4. representation (4.3.4, :mod:`.representation`): meshes for closed frame features, displacement
   and normal textures (Eq. 4.23) for open ones;
5. insertion (4.3.4.2, :mod:`.insertion`) and the tools (4.3.5, :mod:`.tools`): select, copy, cut,
   paste with a space-time transform, fades, trajectory edits; export / import (:mod:`.fileformat`);
6. temporality (4.1.1, :mod:`.temporality`): stationary, transient or periodic.

The feature set is a complex object of 3.1 (:meth:`FeatureSet.as_complex_object`:
``feature_set`` -> ``feature`` -> ``frame_feature``) whose validity checks are core
``CoherencyChecks`` (:mod:`.complex_object`), reported by ``smartshapes info FEATURES.json``.

Example
-------
>>> from smartshapes import fluids                                                  # doctest: +SKIP
>>> fs = fluids.extract_features("shared/data/fluids/drop_splash")                  # doctest: +SKIP
>>> crown = fs.select((0.0, 0.15, 0.2), frame=16, vertices=seq[16].vertices)        # doctest: +SKIP
>>> rep = fluids.copy_feature("shared/data/fluids/drop_splash", fs, crown)          # doctest: +SKIP
>>> fluids.save_feature(rep, "crown.stf")                                           # doctest: +SKIP
>>> frames = fluids.paste_frames("ocean/", [(rep, fluids.SpaceTimeTransform((0, 0, 0), time_scale=2))])  # doctest: +SKIP
"""

import sys as _sys
import types as _types

from smartshapes.core.lazy import lazy_package

# the names below are imported on first use (PEP 562), so "smartshapes fluids --help" does not load the pipeline (numba kernels, trimesh, scipy)
_LAZY = {
    "DEFAULT_EPSILON": "aggregation",
    "DEFAULT_WEIGHTS": "aggregation",
    "SpaceTimeFeature": "aggregation",
    "aggregate": "aggregation",
    "edge_costs": "aggregation",
    "path_cover": "aggregation",
    "DetectionParams": "detection",
    "FrameDetector": "detection",
    "curvature": "detection",
    "FeatureSet": "extraction",
    "extract_features": "extraction",
    "load_features": "extraction",
    "open_sequence": "extraction",
    "feature_from_bytes": "fileformat",
    "feature_to_bytes": "fileformat",
    "load_feature": "fileformat",
    "save_feature": "fileformat",
    "Placement": "insertion",
    "TargetFrame": "insertion",
    "insert_frame": "insertion",
    "FeatureRepresentation": "representation",
    "MeshFrame": "representation",
    "TextureFrame": "representation",
    "represent_feature": "representation",
    "FrameFeature": "segmentation",
    "segment": "segmentation",
    "Temporality": "temporality",
    "temporality": "temporality",
    "CutReport": "tools",
    "PasteReport": "tools",
    "SpaceTimeTransform": "tools",
    "copy_feature": "tools",
    "cut_frames": "tools",
    "paste_frames": "tools",
    "write_frames_like": "tools",
}


# submodules resolve as attributes too, as when ``import smartshapes.fluids`` loaded them all
__getattr__, __dir__ = lazy_package(__name__, _LAZY, globals(), submodules=True)


class _Package(_types.ModuleType):
    """This package's module type: the function ``temporality`` keeps its name over the submodule
    ``temporality`` when that submodule is first imported (the import system binds a submodule as
    an attribute of its package), as it did when this package imported everything at once."""

    def __setattr__(self, name: str, value: object) -> None:
        if name in _LAZY and _LAZY[name] == name and isinstance(value, _types.ModuleType):
            value = getattr(value, name)
        super().__setattr__(name, value)


_sys.modules[__name__].__class__ = _Package

__all__ = [
    "DEFAULT_EPSILON",
    "DEFAULT_WEIGHTS",
    "DetectionParams",
    "FrameDetector",
    "curvature",
    "FrameFeature",
    "segment",
    "SpaceTimeFeature",
    "edge_costs",
    "path_cover",
    "aggregate",
    "FeatureSet",
    "extract_features",
    "load_features",
    "open_sequence",
    "FeatureRepresentation",
    "MeshFrame",
    "TextureFrame",
    "represent_feature",
    "Placement",
    "TargetFrame",
    "insert_frame",
    "SpaceTimeTransform",
    "copy_feature",
    "cut_frames",
    "paste_frames",
    "write_frames_like",
    "CutReport",
    "PasteReport",
    "save_feature",
    "load_feature",
    "feature_to_bytes",
    "feature_from_bytes",
    "Temporality",
    "temporality",
]
