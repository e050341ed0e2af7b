"""The objects layer: the element types the tools edit, their coherency checks, builders and colours (thesis 3.1, 3.4.4).

Between :mod:`smartshapes.core` (the complex object, the coherency protocol) and the tools:
the grammars deform these objects, the example generators and the demo build them. Nothing here
imports a tool.

Modules (imported on use, so ``import smartshapes.objects`` stays cheap):

``tree``
    :func:`~smartshapes.objects.tree.lsystem_tree`, a stochastic bracketed L-system tree built as
    a complex object (thesis 3.1.1.2, Fig. 3.3), its coherency checks
    :data:`~smartshapes.objects.tree.TREE_CHECKS` (thesis 3.1.2.2), mesh and preview.
``house``
    The house as a complex object (thesis 3.4.4.3, Fig. 3.36): its
    :class:`~smartshapes.objects.house.HouseLayout`, the builder
    :func:`~smartshapes.objects.house.build_house`, a random house
    :func:`~smartshapes.objects.house.house` and the checks
    :data:`~smartshapes.objects.house.HOUSE_CHECKS`.
``flock``
    :func:`~smartshapes.objects.flock.flock`, birds in an ellipsoidal cloud (thesis 3.4.4.4, Fig. 3.39).
``lattice``
    :func:`~smartshapes.objects.lattice.hex_points` and the densified outlines the forests and
    villages start on (thesis 3.4.4.4).
``colours``
    The species colours: :data:`~smartshapes.objects.colours.BARK`,
    :data:`~smartshapes.objects.colours.FOLIAGE`, :data:`~smartshapes.objects.colours.TREE_FOLIAGE`,
    :data:`~smartshapes.objects.colours.BIRD_COLOUR` (thesis 3.4.4.5).

The forests, villages and scenes are built with the grammars' own solvers (crown untangling, the
learned spacing), so their generators are in :mod:`smartshapes.grammars.library.generators`.
"""

from __future__ import annotations

__all__: list[str] = []
