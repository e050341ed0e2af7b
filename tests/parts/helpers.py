"""Helpers of the parts tests (import as ``from parts.helpers import ...``): shared models, toy graphs."""

from __future__ import annotations

import numpy as np
from shared_data import require_shared

from smartshapes.parts.shape_graph import ShapeGraph

MODELS = {
    "tractor": "tractor.mpd",
    "eb": "4096 - Micro Wheels - EB Tractor and Trailer.mpd",
    "truck": "10156-1 - LEGO Truck.mpd",
    "crossing": "6071 - Forestmens Crossing.mpd",
}


def model_path(key: str):
    return require_shared("ldraw", "models", MODELS[key])


def graph_from_points(types, points, edges, name="toy") -> ShapeGraph:
    """A shape graph whose parts are small boxes centred on ``points``."""
    P = np.asarray(points, dtype=np.float64)
    if P.shape[1] == 2:
        P = np.column_stack([P, np.zeros(len(P))])
    bb = np.stack([P - 0.1, P + 0.1], axis=1)
    return ShapeGraph([f"n{i}" for i in range(len(types))], list(types), bb, np.asarray(edges), name=name)


def fig1_toy_pair() -> tuple[ShapeGraph, ShapeGraph]:
    """The Fig. 1 example of Liu et al.: the only matching cut removes five dual nodes.

    G1: a Hub joined to a pentagon rim A-B-C-D-E (a wheel graph). G2: a Hub joined to the same
    five rim types, which are not joined to each other but each to a Frame node, the frames
    forming an outer ring. Their only common cut is the Hub's star (S1 = S2 = the hub).
    """
    ang = np.pi / 2 - 2 * np.pi * np.arange(5) / 5
    rim = np.column_stack([np.cos(ang), np.sin(ang)])
    t1 = ["Hub", "A", "B", "C", "D", "E"]
    p1 = np.vstack([[0, 0], rim])
    e1 = [(0, i) for i in range(1, 6)] + [(i, i % 5 + 1) for i in range(1, 6)]
    t2 = ["Hub", "A", "B", "C", "D", "E"] + ["Frame"] * 5
    p2 = np.vstack([[0, 0], rim, 2 * rim])
    e2 = [(0, i) for i in range(1, 6)] + [(i, i + 5) for i in range(1, 6)] + [(6 + k, 6 + (k + 1) % 5) for k in range(5)]
    return graph_from_points(t1, p1, e1, "wheel"), graph_from_points(t2, p2, e2, "spokes")
