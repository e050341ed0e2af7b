"""The example-data verbs of the tools' command lines: ``parts generate``, ``fluids example``, ``waterfalls example``.

Each writes one of the package's procedural examples to a file the tool then reads, so it stands on
the example generators (this package) and on the tool's own writers. The tools' CLI modules
register these verbs (their names, options and help) and name the handlers here by string
(:func:`smartshapes.cli_types.handler`), so a tool does not import the examples layer above it
and ``smartshapes <tool> --help`` imports no generator:

* ``smartshapes parts generate KIND [--seed S] [--size N] -o NAME``: a procedural assembly
  (:func:`smartshapes.examples.assemblies.generate`, thesis 3.2.4) as GLB + graph JSON;
* ``smartshapes fluids example KIND -o FOLDER``: a liquid mesh sequence
  (:mod:`smartshapes.examples.liquid`, thesis 4.3);
* ``smartshapes waterfalls example --terrain T -o SCENE.json``: a controller network following the
  terrain's drainage (:func:`smartshapes.examples.waterfall_scene.example_network`, thesis 4.2).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from smartshapes.errors import BadInput

__all__ = ["parts_generate", "fluids_example", "waterfalls_example"]


def parts_generate(args: argparse.Namespace) -> int:
    """``smartshapes parts generate``: write a procedural assembly as ``NAME.glb`` and ``NAME.graph.json``."""
    from smartshapes.examples.assemblies import generate
    from smartshapes.parts.assembly import save_assembly

    asm = generate(args.kind, args.seed, args.size)
    glb, js = save_assembly(asm, args.output)
    print(f"{args.kind} seed {args.seed}: {asm.n} parts, {len(asm.graph.edges)} connections -> {glb}, {js}")
    return 0


def fluids_example(args: argparse.Namespace) -> int:
    """``smartshapes fluids example``: write a procedural liquid sequence (bumps, ocean or periodic) to a folder."""
    from smartshapes.examples import liquid

    if args.kind == "bumps":
        ex = liquid.bump_animation(frames=args.frames or 40)
    elif args.kind == "periodic":
        ex = liquid.periodic_bumps()
    else:
        ex = liquid.tessendorf_ocean(frames=args.frames or 60, seed=args.seed)
    out = Path(args.output)
    if out.exists() and any(out.iterdir()) and not args.overwrite:
        raise BadInput(f"-o {out}: the folder is not empty; pass --overwrite or choose another one")
    ex.save(out)
    print(f"example: {args.kind}, {len(ex)} frames of {len(ex.frames[0][0])} vertices written to {out}")
    return 0


def waterfalls_example(args: argparse.Namespace) -> int:
    """``smartshapes waterfalls example``: write a controller network on the terrain's drainage as ``SCENE.json``."""
    from smartshapes.core.io import load_heightmap
    from smartshapes.examples.waterfall_scene import example_network
    from smartshapes.waterfalls.controllers import save_scene
    from smartshapes.waterfalls.grid import metric_terrain

    out = Path(args.output)
    if out.suffix.lower() != ".json":
        raise BadInput(f"-o {out}: the scene must be a .json file")
    if out.resolve() == Path(args.terrain).resolve():
        raise BadInput(f"-o {out} is the terrain file; choose another output name")
    terrain = metric_terrain(load_heightmap(args.terrain), cell_size=args.cell_size)
    if not (args.runoff > 0):
        raise BadInput(f"--runoff must be positive (m^3/s per km^2), got {args.runoff}")
    net = example_network(terrain, seed=args.seed, max_controllers=args.controllers, falls=args.falls, runoff=args.runoff)
    save_scene(net, out)
    kinds = [c.type for c in net.controllers.values()]
    print(
        f"waterfalls example: {kinds.count('contact')} contacts, {kinds.count('free_fall')} free falls, {kinds.count('pool')} pools, {len(net.points)} points -> {out}"
    )
    return 0
