#!/usr/bin/env python3
"""Isaac Lab example: terraingen tiles in Isaac Lab's terrain generator, as a curriculum.

Needs Isaac Lab (and Isaac Sim) to run the scene; not runnable on this project's machines. The
sub-terrain function itself, ``terraingen.isaaclab.terraingen_terrain``, needs only trimesh and
is tested in ``python/tests/test_adapters.py``. Isaac Lab calls it once per tile with the row's
difficulty (rounded to one of ``levels`` of our levels) and turns the meshes into one triangle-
mesh collider; the origin (our first spawn site) is where robots of that tile spawn.

Mix it with Isaac Lab's own sub-terrains by adding more entries to ``sub_terrains``; the
``size`` must be a whole number of ``tile_size`` tiles (8 m = 4 tiles of 2 m).
"""

import isaaclab.terrains as terrain_gen
from isaaclab.terrains import TerrainImporterCfg

from terraingen.isaaclab import TerrainGenTerrainCfg

TERRAINGEN_TERRAINS_CFG = terrain_gen.TerrainGeneratorCfg(
    size=(8.0, 8.0),
    border_width=20.0,
    num_rows=10,            # difficulty rows: our levels 0..9
    num_cols=20,
    curriculum=True,
    use_cache=False,
    sub_terrains={
        "terraingen": TerrainGenTerrainCfg(proportion=0.8, tile_size=2.0, overhangs=True,
                                           levels=10),
        "flat": terrain_gen.MeshPlaneTerrainCfg(proportion=0.2),
    },
)

# in a scene config (InteractiveSceneCfg subclass):
terrain = TerrainImporterCfg(
    prim_path="/World/ground",
    terrain_type="generator",
    terrain_generator=TERRAINGEN_TERRAINS_CFG,
    max_init_terrain_level=5,
)
