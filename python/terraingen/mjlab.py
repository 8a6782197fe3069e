"""mjlab adapter: a terraingen terrain as an mjlab sub-terrain, generated per tile by mjlab's own
``TerrainGenerator`` with that tile's difficulty and random generator.

Written against mjlab 1.6.0 (PyPI, ``mjlab/terrains/terrain_generator.py``): a sub-terrain is a
``SubTerrainCfg`` dataclass (fields ``proportion``, ``size``, ``flat_patch_sampling``) whose
method ``function(difficulty, spec, rng) -> TerrainOutput`` adds geoms to the generator's
``spec.body("terrain")`` in the tile's own frame (minimum corner at the origin) and returns them
as ``TerrainGeometry`` entries; the generator then shifts each returned geom's ``pos`` to the
tile's corner, adds the tile corner to ``TerrainOutput.origin`` (the spawn point) and to the
``flat_patches``. ``TerrainGeneratorCfg.size`` overrides every sub-terrain's ``size``.

``TerrainGenSubTerrainCfg`` (a real subclass of mjlab's ``SubTerrainCfg``, made when first
accessed so that ``import terraingen.mjlab`` works without mjlab) maps, per tile:

- ``difficulty`` to our curriculum level ``round(difficulty * (levels - 1))``
  (``terraingen::levels``: easy tiles, high overhangs, wide openings and level plates at 0);
  in curriculum mode mjlab gives row ``r`` of ``num_rows`` the difficulty ``r / (num_rows - 1)``
  (over ``difficulty_range``), so ``levels = num_rows`` makes row ``r`` our level ``r``;
- ``rng`` (the generator's ``numpy.random.Generator``, seeded by ``TerrainGeneratorCfg.seed``)
  to our seed: one 63-bit draw hashed with ``seed``, so the grid is reproducible and every tile
  differs;
- ``size`` to a grid of ``tile_size`` tiles (it must divide);
- the geoms through :func:`terraingen.mujoco.add_to_spec` (classes ``terraingen/ground`` and
  ``terraingen/overhang``, assets prefixed ``terraingen/N/`` for the N-th tile);
- the spawn origin to our first spawn site (flat, with standing clearance), and each named
  ``flat_patch_sampling`` entry to our spawn and goal sites inside its ranges (at most
  ``num_patches``; mjlab fills the rest with the origin). Our sites are computed exactly from
  the solids with our own radius and flatness (``sites`` in the config), not with mjlab's
  ``patch_radius`` / ``max_height_diff``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _tiles

__all__ = ["TerrainGenSubTerrainCfg", "sub_terrain"]

#: Class prefix shared by every tile: one ``terraingen/ground`` and one ``terraingen/overhang``.
CLASS_PREFIX = "terraingen/"

_CLASS = None


def _import_mjlab():
    """mjlab's terrain generator module, or an ImportError naming the pip package."""
    try:
        from mjlab.terrains import terrain_generator
    except ImportError as e:
        raise ImportError("terraingen.mjlab needs mjlab (and its dependencies): "
                          "pip install mjlab") from e
    return terrain_generator


def _tile_prefix(spec) -> str:
    """``terraingen/N/`` with the smallest N whose names are unused in ``spec``."""
    taken = set()
    for group in (spec.meshes, spec.hfields):
        for item in group:
            name = item.name
            if name.startswith(CLASS_PREFIX):
                taken.add(name[len(CLASS_PREFIX):].split("/", 1)[0])
    n = 0
    while str(n) in taken:
        n += 1
    return f"{CLASS_PREFIX}{n}/"


def _patches(cfg, terrain) -> dict[str, np.ndarray] | None:
    """Our spawn and goal sites inside each ``flat_patch_sampling`` entry's ranges."""
    sampling = getattr(cfg, "flat_patch_sampling", None)
    if not sampling:
        return None
    sites = np.concatenate([np.asarray(terrain.spawns, dtype=np.float64).reshape(-1, 3),
                            np.asarray(getattr(terrain, "goals", np.zeros((0, 3))),
                                       dtype=np.float64).reshape(-1, 3)])
    out = {}
    for name, p in sampling.items():
        keep = np.ones(len(sites), dtype=bool)
        for axis, rng in enumerate((p.x_range, p.y_range, p.z_range)):
            keep &= (sites[:, axis] >= rng[0]) & (sites[:, axis] <= rng[1])
        out[name] = sites[keep][: int(p.num_patches)]
    return out


def sub_terrain(cfg, difficulty: float, spec, rng: np.random.Generator):
    """One tile: what ``TerrainGenSubTerrainCfg.function`` does, for any object with its fields.

    Adds the tile's geoms to ``spec.body("terrain")`` (the world body when the spec has no such
    body) in the tile frame and returns mjlab's ``TerrainOutput``.
    """
    tg = _import_mjlab()
    from .mujoco import add_to_spec

    draw = int(rng.integers(0, 2**63 - 1))
    seed = _tiles.seed_for(int(cfg.seed), draw)
    terrain = _tiles.tile_terrain(cfg.size, difficulty=difficulty, seed=seed,
                                  tile_size=cfg.tile_size, overhangs=cfg.overhangs,
                                  levels=cfg.levels, config=cfg.config)
    body = spec.body("terrain")
    if body is None:
        body = spec.worldbody
    geoms = add_to_spec(spec, terrain, prefix=_tile_prefix(spec), class_prefix=CLASS_PREFIX,
                        body=body)
    return tg.TerrainOutput(
        origin=_tiles.spawn_origin(terrain, cfg.size),
        geometries=[tg.TerrainGeometry(geom=g) for g in geoms],
        flat_patches=_patches(cfg, terrain),
    )


def _make_class():
    tg = _import_mjlab()

    @dataclass(kw_only=True)
    class TerrainGenSubTerrainCfg(tg.SubTerrainCfg):
        """A terraingen terrain as an mjlab sub-terrain (see the module docs).

        Fields beyond mjlab's ``proportion``, ``size`` and ``flat_patch_sampling``:
        ``seed`` (mixed with the generator's draw), ``tile_size`` (metres; must divide
        ``size``), ``overhangs``, ``levels`` (curriculum levels that ``difficulty`` is rounded
        to) and ``config`` (passed to :func:`terraingen.generate`, then graded).
        """

        seed: int = 0
        tile_size: float = 2.0
        overhangs: bool = True
        levels: int = 10
        config: Any = None

        def function(self, difficulty: float, spec, rng: np.random.Generator):
            """Adds one tile's geoms to ``spec``; see :func:`terraingen.mjlab.sub_terrain`."""
            return sub_terrain(self, difficulty, spec, rng)

    TerrainGenSubTerrainCfg.__module__ = __name__
    TerrainGenSubTerrainCfg.__qualname__ = "TerrainGenSubTerrainCfg"
    return TerrainGenSubTerrainCfg


def __getattr__(name: str):
    global _CLASS
    if name == "TerrainGenSubTerrainCfg":
        if _CLASS is None:
            _CLASS = _make_class()
        return _CLASS
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
