"""Isaac Lab adapter: a terraingen terrain as an Isaac Lab mesh sub-terrain.

Written against Isaac Lab's ``isaaclab.terrains`` (``sub_terrain_cfg.py``,
``terrain_generator.py`` and ``trimesh/mesh_terrains_cfg.py`` of isaac-sim/IsaacLab, 2025-2026):
a sub-terrain config subclasses ``SubTerrainBaseCfg`` under ``@configclass`` with fields
``function``, ``proportion``, ``size`` and ``flat_patch_sampling``, and sets ``function`` as a
class attribute (as ``MeshPlaneTerrainCfg`` does with ``flat_terrain``). The generator calls
``cfg.function(difficulty, cfg)`` on a copy of the config whose ``seed`` it has replaced by
``TerrainGeneratorCfg.seed`` (and to which it adds ``difficulty``); the function returns
``(list[trimesh.Trimesh], origin)`` with the meshes spanning ``[0, size[0]] x [0, size[1]]``
and ``origin`` the point in that frame where robots spawn, ``z`` the ground height there. The
generator concatenates the meshes, centres the tile, and caches tiles by the hash of that copy.

:func:`terraingen_terrain` makes one tile: our terrain of ``size`` (a whole number of
``tile_size`` tiles), graded to level ``round(difficulty * (levels - 1))``, seeded by a hash of
``(seed, difficulty)`` so that the same config and difficulty always give the same tile (which is
what Isaac Lab's cache assumes) and different tiles differ. It returns our ground and overhang
meshes (every solid a closed, outward triangle mesh, as in the OBJ export; Isaac Lab makes one
triangle-mesh collider of them) and our first spawn site as the origin.

``TerrainGenTerrainCfg`` (made when first accessed) subclasses Isaac Lab's ``SubTerrainBaseCfg``
when ``isaaclab`` is importable, and otherwise is a plain dataclass with the same fields, so the
function can be used and tested with trimesh alone. Isaac Lab's flat-patch sampling
(``flat_patch_sampling``) runs on the returned meshes as for any mesh terrain.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _tiles

__all__ = ["TerrainGenTerrainCfg", "terraingen_terrain", "ISAACLAB_AVAILABLE"]

_CLASS = None


def _import_trimesh():
    try:
        import trimesh
    except ImportError as e:
        raise ImportError("terraingen.isaaclab needs trimesh: pip install trimesh") from e
    return trimesh


def _isaaclab_base():
    """Isaac Lab's ``(configclass, SubTerrainBaseCfg)``, or ``None`` when not importable."""
    try:
        from isaaclab.terrains import SubTerrainBaseCfg
        from isaaclab.utils import configclass
    except Exception:  # ImportError, or Isaac Sim's runtime missing behind isaaclab
        return None
    return configclass, SubTerrainBaseCfg


def terraingen_terrain(difficulty: float, cfg) -> tuple[list, np.ndarray]:
    """Isaac Lab sub-terrain function: ``(meshes, origin)`` for one tile.

    Args:
        difficulty: in [0, 1]; rounded to one of ``cfg.levels`` curriculum levels.
        cfg: a :class:`TerrainGenTerrainCfg` (or any object with its fields).

    Returns:
        ``[ground, overhangs]`` as ``trimesh.Trimesh`` in the tile frame (the overhang mesh is
        left out when there are none), and the origin ``(x, y, z)``: our first spawn site.
    """
    trimesh = _import_trimesh()
    seed = _tiles.seed_for(int(cfg.seed or 0), float(difficulty))
    terrain = _tiles.tile_terrain(cfg.size, difficulty=difficulty, seed=seed,
                                  tile_size=cfg.tile_size, overhangs=cfg.overhangs,
                                  levels=cfg.levels, config=cfg.config)
    meshes = []
    for part in ("ground", "overhangs"):
        vertices, faces = terrain.mesh(part)
        if len(faces):
            meshes.append(trimesh.Trimesh(vertices=np.asarray(vertices, dtype=np.float64),
                                          faces=np.asarray(faces, dtype=np.int64),
                                          process=False))
    return meshes, _tiles.spawn_origin(terrain, cfg.size)


def _make_class():
    base = _isaaclab_base()
    if base is not None:
        configclass, SubTerrainBaseCfg = base

        @configclass
        class TerrainGenTerrainCfg(SubTerrainBaseCfg):
            """A terraingen terrain as an Isaac Lab sub-terrain (see the module docs)."""

            function = terraingen_terrain

            seed: int | None = 0
            """Our seed; Isaac Lab's generator replaces it by ``TerrainGeneratorCfg.seed``."""
            tile_size: float = 2.0
            """Edge of our square tiles, metres; must divide ``size``."""
            overhangs: bool = True
            """Whether to place overhangs."""
            levels: int = 10
            """Curriculum levels that the difficulty is rounded to."""
            config: Any = None
            """Passed to :func:`terraingen.generate` (then graded to the level)."""

    else:

        @dataclass
        class TerrainGenTerrainCfg:
            """Stand-in with the fields of Isaac Lab's ``SubTerrainBaseCfg`` (used when
            ``isaaclab`` is not importable) plus ours; see the module docs."""

            function: Any = terraingen_terrain
            proportion: float = 1.0
            size: tuple[float, float] = (10.0, 10.0)
            flat_patch_sampling: dict | None = None
            seed: int | None = 0
            tile_size: float = 2.0
            overhangs: bool = True
            levels: int = 10
            config: Any = field(default=None)

    TerrainGenTerrainCfg.__module__ = __name__
    TerrainGenTerrainCfg.__qualname__ = "TerrainGenTerrainCfg"
    return TerrainGenTerrainCfg


def __getattr__(name: str):
    global _CLASS
    if name == "TerrainGenTerrainCfg":
        if _CLASS is None:
            _CLASS = _make_class()
        return _CLASS
    if name == "ISAACLAB_AVAILABLE":
        return _isaaclab_base() is not None
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
