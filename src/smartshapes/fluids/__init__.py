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

from smartshapes.fluids.aggregation import DEFAULT_EPSILON, DEFAULT_WEIGHTS, SpaceTimeFeature, aggregate, edge_costs, path_cover
from smartshapes.fluids.detection import DetectionParams, FrameDetector, curvature
from smartshapes.fluids.extraction import FeatureSet, extract_features, load_features, open_sequence
from smartshapes.fluids.fileformat import feature_from_bytes, feature_to_bytes, load_feature, save_feature
from smartshapes.fluids.insertion import Placement, TargetFrame, insert_frame
from smartshapes.fluids.representation import FeatureRepresentation, MeshFrame, TextureFrame, represent_feature
from smartshapes.fluids.segmentation import FrameFeature, segment
from smartshapes.fluids.temporality import Temporality, temporality
from smartshapes.fluids.tools import (CutReport, PasteReport, SpaceTimeTransform, copy_feature, cut_frames, paste_frames,
                                      write_frames_like)

__all__ = [
    "DEFAULT_EPSILON", "DEFAULT_WEIGHTS", "DetectionParams", "FrameDetector", "curvature", "FrameFeature", "segment",
    "SpaceTimeFeature", "edge_costs", "path_cover", "aggregate", "FeatureSet", "extract_features", "load_features",
    "open_sequence", "FeatureRepresentation", "MeshFrame", "TextureFrame", "represent_feature", "Placement",
    "TargetFrame", "insert_frame", "SpaceTimeTransform", "copy_feature", "cut_frames", "paste_frames",
    "write_frames_like", "CutReport", "PasteReport", "save_feature", "load_feature", "feature_to_bytes",
    "feature_from_bytes", "Temporality", "temporality",
]
