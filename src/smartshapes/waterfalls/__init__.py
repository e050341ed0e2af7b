"""Vector editing of coherent waterfall scenes over real terrains (thesis 4.2; Emilien et al., CGF 2015).

The pipeline of Fig. 4.2, one tested function per stage:

1. :class:`ControllerNetwork` U -- cardinal-spline controllers (contact / free fall / pool) over
   shared control points (:mod:`.controllers`; SCENE.json schema there);
2. :func:`correct_slopes` -- loops removed, points moved to the minimum slope with the least
   change (weighted isotonic regression, :mod:`.isotonic`; our departure from Fig. 4.4);
3. :func:`build_hydraulic_graph` G -- source / well / branch / pool nodes, flows by Eqs. 4.1-4.2;
4. :func:`build_waterfall_network` W -- fine trajectories (Eqs. 4.3-4.5), types by the slope-flow
   classification (Table 4.1), width and depth by hydraulic geometry and speed by Eq. 4.6;
5. :func:`build_integration_mesh` M -- ribbons, branch polygons, pools and falls, joined watertight;
6. :func:`build_maps` -- water (with its fractional coverage of each cell), foam, rocks, waves and
   the 2D speed (Eqs. 4.7-4.9, stable fluids);
7. :func:`adapt_terrain` -- riverbanks, riverbeds and overhangs by constrained Poisson diffusion
   of height differences, bounded by the riverbed (:mod:`.poisson`, a Numba geometric multigrid).

:mod:`.render3d` draws the oblique 3D view of a build (``render.png``); :mod:`.realism` measures a
build on real terrain (carve depth, raised cells, water against its bed, flow against width,
nodata) against the targets of issue 13.

The controller network and a built scene are complex objects of 3.1
(:meth:`ControllerNetwork.as_complex_object`, :meth:`SceneResult.as_complex_object`:
``controller_network`` -> ``controller`` -> ``control_point``, plus the nodes of G) whose validity
checks are core ``CoherencyChecks`` (:mod:`.complex_object`), reported by ``smartshapes info`` on
SCENE.json and network.json.

:func:`build_scene` runs them all with per-stage timings; :class:`WaterfallScene` updates a scene
incrementally after an edit; :func:`write_outputs` writes a build folder atomically.

>>> from smartshapes.examples.terrain import fbm_terrain
>>> from smartshapes.examples.waterfall_scene import example_network
>>> from smartshapes.waterfalls import build_scene, metric_terrain
>>> T = metric_terrain(fbm_terrain((65, 65), seed=1))
>>> scene = build_scene(example_network(T, seed=0), T)
>>> scene.check()["conservation"]["worst_m3s"] < 1e-9
True

Threads: importing this package sets ``OMP_WAIT_POLICY=PASSIVE`` unless the environment already
sets it, before Numba's OpenMP runtime starts. With the default (active) policy, idle OpenMP
workers spin after every parallel kernel; on a two-core machine shared with other work they
then take the core the next serial step needs, which measured 3-6x slower terrain adaptations.
"""

import os as _os

_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from smartshapes.core.lazy import lazy_package

# the names below are imported on first use (PEP 562), so "smartshapes waterfalls --help" does not load the pipeline (numba kernels, scipy)
_LAZY = {
    "APPEARANCE": "classification",
    "ARCHETYPES": "classification",
    "TYPES": "classification",
    "classify": "classification",
    "segment_hydraulics": "classification",
    "Controller": "controllers",
    "ControllerNetwork": "controllers",
    "ControlPoint": "controllers",
    "cardinal_spline": "controllers",
    "load_scene": "controllers",
    "save_scene": "controllers",
    "write_outputs": "export",
    "TerrainGrid": "grid",
    "metric_terrain": "grid",
    "HydraulicGraph": "hydraulics",
    "build_hydraulic_graph": "hydraulics",
    "ParameterMaps": "maps",
    "build_maps": "maps",
    "IntegrationMesh": "mesh",
    "SplashEmitters": "mesh",
    "build_integration_mesh": "mesh",
    "WaterfallNetwork": "network",
    "build_waterfall_network": "network",
    "WaterfallParams": "params",
    "SceneResult": "pipeline",
    "WaterfallScene": "pipeline",
    "build_scene": "pipeline",
    "check_scene": "pipeline",
    "PoissonHierarchy": "poisson",
    "solve_constrained_poisson": "poisson",
    "CorrectedNetwork": "slope",
    "correct_slopes": "slope",
    "TerrainAdaptation": "terrain",
    "adapt_terrain": "terrain",
}


# submodules resolve as attributes too, as when ``import smartshapes.waterfalls`` loaded them all
__getattr__, __dir__ = lazy_package(__name__, _LAZY, globals(), submodules=True)


__all__ = [
    "APPEARANCE",
    "ARCHETYPES",
    "TYPES",
    "Controller",
    "ControllerNetwork",
    "ControlPoint",
    "CorrectedNetwork",
    "HydraulicGraph",
    "IntegrationMesh",
    "ParameterMaps",
    "PoissonHierarchy",
    "SceneResult",
    "SplashEmitters",
    "TerrainAdaptation",
    "TerrainGrid",
    "WaterfallNetwork",
    "WaterfallParams",
    "WaterfallScene",
    "adapt_terrain",
    "build_hydraulic_graph",
    "build_integration_mesh",
    "build_maps",
    "build_scene",
    "build_waterfall_network",
    "cardinal_spline",
    "check_scene",
    "classify",
    "correct_slopes",
    "load_scene",
    "metric_terrain",
    "save_scene",
    "segment_hydraulics",
    "solve_constrained_poisson",
    "write_outputs",
]
