"""Shared by the simulator adapters (``terraingen.mjlab``, ``terraingen.isaaclab``): one
terraingen terrain as one sub-terrain ("tile") of a simulator's terrain grid.

It owns the three conventions both adapters follow: how a sub-terrain size becomes our tile
grid, how a difficulty in ``[0, 1]`` becomes one of our curriculum levels (``src/levels.rs``),
and which point is the sub-terrain's spawn origin.
"""

from __future__ import annotations

import hashlib
import math
import struct
import warnings

import numpy as np

__all__ = ["grid_for", "level_for", "seed_for", "tile_terrain", "spawn_origin"]

#: Tolerance, metres, for a sub-terrain size to count as a whole number of tiles.
SIZE_TOLERANCE = 1e-6


def grid_for(size, tile_size: float) -> tuple[int, int]:
    """Tiles along x and y for a sub-terrain of ``size`` (metres) with square tiles of
    ``tile_size``; fails unless each side is a whole number (at least 1) of tiles."""
    if not tile_size > 0 or not math.isfinite(tile_size):
        raise ValueError(f"tile_size must be a positive number of metres, got {tile_size!r}")
    grid = []
    for axis, side in zip("xy", size):
        n = round(float(side) / tile_size)
        if n < 1 or abs(n * tile_size - float(side)) > SIZE_TOLERANCE:
            raise ValueError(
                f"sub-terrain size {tuple(size)}: its {axis} side {side} m is not a whole "
                f"number of {tile_size} m tiles; choose a size or tile_size that divide")
        grid.append(int(n))
    return grid[0], grid[1]


def level_for(difficulty: float, levels: int) -> int:
    """The curriculum level (``0..levels-1``) nearest to ``difficulty``, clamped to [0, 1].

    Our level ``L`` of ``levels`` has difficulty ``L / (levels - 1)`` (``terraingen::levels``),
    so a difficulty that is exactly a level's maps to that level.
    """
    if levels < 1:
        raise ValueError(f"levels must be at least 1, got {levels}")
    d = float(difficulty)
    if not math.isfinite(d):
        raise ValueError(f"difficulty must be a finite number, got {difficulty!r}")
    # half up (not Python's round-half-even): 0.5 of 10 levels is level 5 of 0..9
    return int(math.floor(min(max(d, 0.0), 1.0) * (levels - 1) + 0.5))


def seed_for(*parts) -> int:
    """A 64-bit seed hashed (BLAKE2b) from ints and floats, stable across runs and machines."""
    h = hashlib.blake2b(digest_size=8, person=b"tg-adapter")
    for p in parts:
        if isinstance(p, float):
            h.update(b"f" + struct.pack("<d", p))
        else:
            h.update(b"i" + int(p).to_bytes(16, "little", signed=True))
    return int.from_bytes(h.digest(), "little")


def tile_terrain(size, *, difficulty: float, seed: int, tile_size: float, overhangs: bool,
                 levels: int, config=None):
    """Generates the terrain of one sub-terrain: ``size`` metres, graded to the level of
    ``difficulty`` out of ``levels``."""
    import terraingen

    grid = grid_for(size, tile_size)
    level = level_for(difficulty, levels)
    return terraingen.generate(seed=int(seed), grid=grid, tile_size=float(tile_size),
                               overhangs=bool(overhangs), config=config, level=level,
                               levels=int(levels))


def spawn_origin(terrain, size) -> np.ndarray:
    """The sub-terrain's spawn origin in its own frame: our first spawn site (on flat ground
    with standing clearance, z = ground height), or the centre of the tile at the heightmap's
    height with a warning when the terrain has none."""
    spawns = np.asarray(terrain.spawns, dtype=np.float64).reshape(-1, 3)
    if len(spawns):
        return spawns[0].copy()
    warnings.warn("the terrain has no spawn site; using the centre of the sub-terrain",
                  RuntimeWarning, stacklevel=3)
    res = 0.05
    hm = np.asarray(terrain.heightmap(res))
    cx, cy = float(size[0]) / 2, float(size[1]) / 2
    iy = min(int(cy / res), hm.shape[0] - 1)
    ix = min(int(cx / res), hm.shape[1] - 1)
    return np.array([cx, cy, float(hm[iy, ix])])
