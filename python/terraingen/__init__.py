"""terraingen: procedural terrains with overhangs for training and benchmarking legged robots
in confined spaces (steps, stairs, ramps and rough ground solved by Wave Function Collapse,
with overhanging boxes, beams, tilted plates and narrow openings above them).

The generator is the Rust crate ``terraingen``; this package binds it (``terraingen._native``)
and returns numpy arrays. Units are metres, Z is up, and a terrain's minimum corner is the
origin.

>>> import terraingen
>>> t = terraingen.generate(seed=3, grid=(6, 6))
>>> vertices, faces = t.mesh()
>>> t.save("out/t3/", formats=["mjcf", "meta"])  # the files the CLI writes

Importing this package imports only numpy; ``Terrain.to_trimesh`` imports trimesh, and the
simulator adapters (``terraingen.gym``, ``terraingen.mujoco``, ...) import their simulator
when they are imported themselves.
"""

from ._native import (
    TAGS,
    BatchError,
    ConfigError,
    ExportError,
    FamilyError,
    HeightfieldError,
    IoError,
    ParseError,
    PolicyError,
    SolverError,
    Terrain,
    TerrainGenError,
    TilesError,
    TooLargeError,
    __version__,
    generate,
    tiles,
)

__all__ = [
    "TAGS",
    "BatchError",
    "ConfigError",
    "ExportError",
    "FamilyError",
    "HeightfieldError",
    "IoError",
    "ParseError",
    "PolicyError",
    "SolverError",
    "Terrain",
    "TerrainGenError",
    "TilesError",
    "TooLargeError",
    "__version__",
    "generate",
    "tiles",
]
