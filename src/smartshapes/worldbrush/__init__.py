"""Worldbrush (thesis 3.3, Emilien et al. 2015): learn distribution colors from a world and paint new ones.

A world (:class:`World`) holds typed elements (arrays per type index), graphs and maps. The
pipette (:func:`pipette`) learns a *color* -- intensities, PCFs within a type and against lower
types, graph and map correlation functions, and the interaction matrix that says which of them
synthesis uses -- from a zone; a palette (:class:`Palette`) stores colors. Painting tools
(:func:`paste`, :func:`brush`, :func:`gradient`, :func:`stretch`, :func:`move`) synthesise new
distributions with a Metropolis-Hastings birth/death sampler (Algorithm 2) whose acceptance ratio
costs O(neighbours) on a uniform grid; :func:`interpolate_colors` blends colors by 1D optimal
transport of their histograms.

>>> import numpy as np
>>> from smartshapes.worldbrush import World, pipette, paste, rect_zone
>>> rng = np.random.default_rng(0)
>>> w = World((0, 2, 0, 1), ["tree"], rng.random((60, 2)) * [1, 1], np.zeros(60, int))
>>> color = pipette(w, rect_zone(0, 0, 1, 1), "forest").calibrated(rng=rng, iterations=2)
>>> out, report = paste(w, color, rect_zone(1, 0, 2, 1), rng=rng)
>>> report["types"]["tree"]["count"] > 40
True
"""

from smartshapes.worldbrush.color import Color, Palette, default_interactions, parse_interactions, pipette
from smartshapes.worldbrush.descriptors import GCF, MCF, PCF, gcf_histogram, mcf_histogram, pcf_histogram, pcf_kernel, segment_distances, significance
from smartshapes.worldbrush.interpolation import icdf_barycenter, interpolate_colors, interpolate_histogram
from smartshapes.worldbrush.io import load_palette, load_world, save_palette, save_world
from smartshapes.worldbrush.strauss import PiecewiseStrauss, interpolate_strauss, learn_strauss
from smartshapes.worldbrush.synthesis import SynthesisModel, calibrate, synthesize
from smartshapes.worldbrush.tools import brush, gradient, move, paste, stretch
from smartshapes.worldbrush.world import Graph, World
from smartshapes.worldbrush.zones import Zone, disc_zone, polygon_zone, rect_zone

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
