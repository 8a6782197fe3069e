#!/usr/bin/env python3
"""mjlab example: terraingen tiles in mjlab's terrain generator, as a curriculum.

mjlab's ``TerrainGenerator`` calls ``TerrainGenSubTerrainCfg.function(difficulty, spec, rng)``
once per tile: our geoms (boxes, convex ramp meshes, hfields, classes ``terraingen/ground`` and
``terraingen/overhang``) are added to the scene's ``MjSpec`` directly, with no file. Rows are
difficulties, rounded to our ``levels``; the tile seeds come from the generator's ``seed``.

In a task config (mjlab 1.6.0)::

    from mjlab.terrains import TerrainEntityCfg, TerrainGeneratorCfg
    from terraingen.mjlab import TerrainGenSubTerrainCfg

    terrain = TerrainEntityCfg(
        terrain_type="generator",
        terrain_generator=TerrainGeneratorCfg(
            seed=0, size=(8.0, 8.0), num_rows=10, num_cols=4, curriculum=True,
            border_width=2.0,
            sub_terrains={"terraingen": TerrainGenSubTerrainCfg(tile_size=2.0, levels=10)},
        ),
    )

Run as a script it builds a small grid with mjlab's generator into a bare ``MjSpec`` and prints
what it made (needs ``pip install mjlab``; tested the same way in
``python/tests/test_adapters.py::test_mjlab_generator_places_our_tiles``).
"""

import mujoco
from mjlab.terrains import TerrainGenerator, TerrainGeneratorCfg

from terraingen.mjlab import TerrainGenSubTerrainCfg


def main() -> None:
    cfg = TerrainGeneratorCfg(
        seed=0, size=(8.0, 8.0), num_rows=3, num_cols=1, curriculum=True, border_width=1.0,
        sub_terrains={"terraingen": TerrainGenSubTerrainCfg(tile_size=2.0, levels=3)})
    generator = TerrainGenerator(cfg)
    spec = mujoco.MjSpec()
    generator.compile(spec)
    model = spec.compile()
    print(f"{model.ngeom} geoms, {model.nmesh} meshes, {model.nhfield} hfields")
    for row in range(cfg.num_rows):
        print(f"row {row}: spawn origin {generator.terrain_origins[row, 0].round(3)}")


if __name__ == "__main__":
    main()
