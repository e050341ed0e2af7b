"""Worldbrush (thesis 3.3, Emilien et al. 2015): learn distribution colors from a world and paint new ones.

A world (:class:`World`) holds typed elements (arrays per type index), graphs and maps. The
pipette (:func:`pipette`) learns a *color* -- intensities, PCFs within a type and against lower
types, graph and map correlation functions, and the interaction matrix that says which of them
synthesis uses -- from a zone; a palette (:class:`Palette`) stores colors. Painting tools
(:func:`paste`, :func:`brush`, :func:`gradient`, :func:`stretch`, :func:`move`) synthesise new
distributions with a Metropolis-Hastings birth/death sampler (Algorithm 2) whose acceptance ratio
costs O(neighbours) on a uniform grid; :func:`tiled_paste` paints a large zone in tiles with halos,
here or on any ``concurrent.futures.Executor`` (:mod:`~smartshapes.worldbrush.tiling`);
:func:`interpolate_colors` blends colors by 1D optimal transport of their histograms.

>>> import numpy as np
>>> from smartshapes.worldbrush import World, pipette, paste, rect_zone
>>> rng = np.random.default_rng(0)
>>> w = World((0, 2, 0, 1), ["tree"], rng.random((60, 2)) * [1, 1], np.zeros(60, int))
>>> color = pipette(w, rect_zone(0, 0, 1, 1), "forest").calibrated(rng=rng, iterations=2)
>>> out, report = paste(w, color, rect_zone(1, 0, 2, 1), rng=rng)
>>> report["types"]["tree"]["count"] > 40
True
"""

from smartshapes.core.lazy import lazy_package

# the names below are imported on first use (PEP 562), so "smartshapes worldbrush --help" does not load numba and scipy
_LAZY = {
    "Color": "color",
    "Palette": "color",
    "default_interactions": "color",
    "parse_interactions": "color",
    "pipette": "color",
    "GCF": "descriptors",
    "MCF": "descriptors",
    "PCF": "descriptors",
    "gcf_histogram": "descriptors",
    "mcf_histogram": "descriptors",
    "pcf_histogram": "descriptors",
    "pcf_kernel": "descriptors",
    "segment_distances": "descriptors",
    "significance": "descriptors",
    "icdf_barycenter": "interpolation",
    "interpolate_colors": "interpolation",
    "interpolate_histogram": "interpolation",
    "load_palette": "io",
    "load_world": "io",
    "save_palette": "io",
    "save_world": "io",
    "PiecewiseStrauss": "strauss",
    "interpolate_strauss": "strauss",
    "learn_strauss": "strauss",
    "SynthesisModel": "synthesis",
    "calibrate": "synthesis",
    "synthesize": "synthesis",
    "brush": "tools",
    "gradient": "tools",
    "move": "tools",
    "paste": "tools",
    "stretch": "tools",
    "tiled_paste": "tiling",
    "Graph": "world",
    "World": "world",
    "Zone": "zones",
    "disc_zone": "zones",
    "polygon_zone": "zones",
    "rect_zone": "zones",
}


# submodules resolve as attributes too, as when ``import smartshapes.worldbrush`` loaded them all
__getattr__, __dir__ = lazy_package(__name__, _LAZY, globals(), submodules=True)


__all__ = [
    "World",
    "Graph",
    "Zone",
    "rect_zone",
    "polygon_zone",
    "disc_zone",
    "Color",
    "Palette",
    "pipette",
    "default_interactions",
    "parse_interactions",
    "PCF",
    "GCF",
    "MCF",
    "pcf_kernel",
    "pcf_histogram",
    "gcf_histogram",
    "mcf_histogram",
    "segment_distances",
    "significance",
    "SynthesisModel",
    "calibrate",
    "synthesize",
    "paste",
    "brush",
    "gradient",
    "stretch",
    "move",
    "tiled_paste",
    "interpolate_colors",
    "interpolate_histogram",
    "icdf_barycenter",
    "PiecewiseStrauss",
    "learn_strauss",
    "interpolate_strauss",
    "load_world",
    "save_world",
    "load_palette",
    "save_palette",
]
