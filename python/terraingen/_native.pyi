"""Type stubs of ``terraingen._native``, the Rust extension module (PyO3). Import
``terraingen`` instead; it re-exports everything here. Units are metres, Z is up, and a
terrain's minimum corner is the origin."""

import os
from typing import Any, final, Dict, List, Literal, Optional, Sequence, Tuple, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str

TAGS: Tuple[str, str]
"""Tag names by number, ``("ground", "overhang")`` (``boxes["tag"]`` of ``Terrain.solids()``)."""

_PathLike = Union[str, "os.PathLike[str]"]
_Part = Literal["all", "ground", "overhangs"]
_Formats = Union[str, Sequence[str]]

class TerrainGenError(ValueError):
    """Base class of every error terraingen raises (a ``ValueError``); the message is the
    crate's whole error chain."""

class ConfigError(TerrainGenError):
    """A config value is out of range, or a config dict has an unknown field or a value of
    the wrong type."""

class ParseError(TerrainGenError):
    """A RON file (a config or a tile family) is malformed; the message names file, line and
    column."""

class TilesError(TerrainGenError):
    """The tile set is empty or no tile fits a constraint, or a tile name is unknown."""

class FamilyError(TilesError):
    """A tile family file is well-formed but describes invalid geometry or parameters."""

class SolverError(TerrainGenError):
    """The Wave Function Collapse solver found no solution."""

class HeightfieldError(TerrainGenError):
    """The numbers of a heightfield solid are inconsistent."""

class IoError(TerrainGenError, OSError):
    """Reading or writing a file or folder failed (also an ``OSError``); the message names
    the path and the operating system's reason."""

class ExportError(TerrainGenError):
    """An output format name or file extension is not one terraingen writes."""

class BatchError(TerrainGenError):
    """A batch folder holds a batch made with other parameters, or its manifest is unusable."""

class PolicyError(TerrainGenError):
    """A policy (an ONNX file or a built-in name) cannot be loaded or run."""

class TooLargeError(TerrainGenError):
    """A size the caller controls exceeds a documented budget (checked before allocating)."""

class _ConvexSolid(TypedDict):
    """A prism (ramp, wedge) as a closed convex mesh with outward counter-clockwise
    triangles."""

    index: int
    tag: Literal["ground", "overhang"]
    vertices: npt.NDArray[np.float32]  # [k, 3]
    faces: npt.NDArray[np.int32]  # [m, 3]

class _HeightfieldSolid(TypedDict):
    """A rough-ground block: ``heights[j, i]`` (shape ``[ny + 1, nx + 1]``; rows are y from
    ``min[1]``, columns x from ``min[0]``) is the top at vertex ``(min.x + i·(max.x −
    min.x)/nx, min.y + j·(max.y − min.y)/ny)``; cell ``(i, j)`` is the triangles ``(i,j)
    (i+1,j) (i+1,j+1)`` and ``(i,j) (i+1,j+1) (i,j+1)``, or with ``flipped`` ``(i,j) (i+1,j)
    (i,j+1)`` and ``(i+1,j) (i+1,j+1) (i,j+1)``; the solid spans from ``bottom`` up.
    MuJoCo's hfield rows run the other way (first row = +y edge): the MJCF file's
    ``elevation`` is ``numpy.flipud(heights)``."""

    index: int
    tag: Literal["ground", "overhang"]
    min: npt.NDArray[np.float32]  # [2]
    max: npt.NDArray[np.float32]  # [2]
    bottom: float
    heights: npt.NDArray[np.float32]  # [ny + 1, nx + 1]
    flipped: bool

class _Solids(TypedDict):
    """``Terrain.solids()``: ``index`` is a solid's position in the crate's solid list (the
    MJCF file's order).

    ``boxes`` is a structured array with dtype ``[("index", "<i4"), ("tag", "u1"),
    ("center", "<f4", (3,)), ("half_extents", "<f4", (3,)), ("quat", "<f4", (4,))]``: tag 0
    ground, 1 overhang; quat ``(w, x, y, z)``, identity for axis-aligned boxes."""

    boxes: npt.NDArray[np.void]
    convex: List[_ConvexSolid]
    heightfields: List[_HeightfieldSolid]

@final
class Terrain:
    """A generated terrain: closed, non-overlapping solids tagged ground or overhang, in
    metres, Z up, with the terrain's minimum corner at the origin. Made by
    ``terraingen.generate`` and ``terraingen.course``; derived products are computed on
    request."""

    @property
    def seed(self) -> int:
        """The seed the terrain was generated from."""
    @property
    def grid(self) -> Tuple[int, int]:
        """Tiles along x and y, ``(width, height)``."""
    @property
    def tile_size(self) -> float:
        """Edge length of a tile, metres."""
    @property
    def bounds(self) -> npt.NDArray[np.float32]:
        """``[[xmin, ymin, zmin], [xmax, ymax, zmax]]`` of all solids, ``float32 (2, 3)``."""
    @property
    def config(self) -> Dict[str, Any]:
        """The config the terrain was generated with (graded, for a level), the RON config's
        fields as a dict (the metadata's ``config``); ``generate(seed=t.seed,
        config=t.config)`` makes the same terrain."""
    @property
    def course(self) -> Optional[Dict[str, Any]]:
        """A benchmark course's record (the metadata's ``course``: kind, value, background,
        seed, name, start, goal, feature), or None for other terrains."""
    @property
    def tile_names(self) -> List[str]:
        """Tile name per cell, row-major: ``names[y * width + x]``."""
    @property
    def solid_count(self) -> int:
        """Number of solids (ground and overhangs)."""
    @property
    def overhang_count(self) -> int:
        """Number of overhangs placed."""
    @property
    def spawns(self) -> npt.NDArray[np.float32]:
        """Spawn points ``[k, 3]`` (x, y, ground height), the metadata's ``spawns``; a
        course's start."""
    @property
    def goals(self) -> npt.NDArray[np.float32]:
        """Goal points ``[k, 3]``, the metadata's ``goals``; a course's goal."""
    @property
    def metadata(self) -> Dict[str, Any]:
        """The metadata JSON's content (what ``save(dir, formats="meta")`` writes)."""
    def mesh(
        self, part: _Part = "all"
    ) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.int32]]:
        """``(vertices [n, 3] float32, faces [m, 3] int32)`` of ``part``: closed meshes with
        outward counter-clockwise triangles, as the OBJ/STL/PLY/GLB/USD files hold;
        ``"all"`` is the ground followed by the overhangs."""
    def to_trimesh(self, part: _Part = "all") -> Any:
        """``mesh(part)`` as a ``trimesh.Trimesh`` (``process=False``); needs ``pip install
        trimesh``."""
    def solids(self, merged: bool = False) -> _Solids:
        """The solids as collider primitives (see ``_Solids``); with ``merged``, as the default
        MJCF file writes them: the ground's axis-aligned boxes merged, and each ramp and ramp
        corner as one 1 x 1 heightfield with the same surface."""
    def heightmap(self, resolution: float = 0.05) -> npt.NDArray[np.float32]:
        """Top of the ground ignoring overhangs, ``a[iy, ix]`` at ``x = (ix + 0.5)·res``,
        ``y = (iy + 0.5)·res`` (row 0 = minimum y); the ``S_heightmap.npy`` values."""
    def clearance(self, resolution: float = 0.05) -> npt.NDArray[np.float32]:
        """Free height from the ground to the lowest overhang above (``inf`` where open),
        layout as ``heightmap``; the ``S_clearance.npy`` values."""
    def voxels(self, size: float = 0.1) -> npt.NDArray[np.uint8]:
        """Occupancy ``a[ix, iy, iz]`` (1 where the voxel centre ``origin + (i + 0.5)·size``
        is inside a solid), from the ground's bottom to the highest solid; the
        ``S_voxels.npy`` values."""
    def voxel_origin(self, size: float = 0.1) -> npt.NDArray[np.float32]:
        """World position ``(x, y, z)`` of the voxel grid's minimum corner."""
    def save(
        self,
        path: _PathLike,
        formats: Optional[_Formats] = None,
        name: Optional[str] = None,
        resolution: float = 0.05,
        voxel_size: float = 0.1,
        y_up: bool = False,
        mjcf_names: bool = False,
    ) -> List[str]:
        """Writes the terrain's files all or nothing, as the CLI's ``--out PATH [--formats
        LIST] [--name NAME]``: into a folder (with ``formats``, an existing folder, or a path
        ending in ``/``; default formats ``obj,meta``) or the one file ``path`` (format by
        extension). Returns the paths written, the metadata last."""
    def __reduce__(self) -> Tuple[Any, Tuple[str]]:
        """Pickles as how the terrain was made; unpickling makes it again (equal)."""
    def __eq__(self, other: object, /) -> bool:
        """Equal when the solids, tile grid, seed, config and course are."""

def generate(
    seed: int = 0,
    grid: Optional[Tuple[int, int]] = None,
    tile_size: Optional[float] = None,
    overhangs: Optional[bool] = None,
    config: Union[None, Dict[str, Any], _PathLike] = None,
    tiles: Optional[_PathLike] = None,
    level: Optional[int] = None,
    levels: Optional[int] = None,
) -> Terrain:
    """Generates a terrain, the same one (same bytes when saved) as ``terraingen --seed SEED
    [--grid WxH] [--tile-size S] [--no-overhangs] [--config FILE] [--tiles DIR]``. ``config``
    is a RON file path, a dict of the same fields, or None (defaults: grid 20 x 20, tile size
    2.0 m, overhangs on); ``grid``, ``tile_size`` and ``overhangs=False`` override it.
    ``level=k, levels=n`` grade the config as ``terraingen batch --levels n`` does for
    terrain ``k``. Releases the GIL."""

def tiles(tiles: Optional[_PathLike] = None) -> Dict[str, Any]:
    """``{"total": 1570, "families": {"flat": 25, ...}}``, as ``terraingen tiles --json``."""

class _CourseSpec(TypedDict):
    """One benchmark course as ``courses()`` lists it; ``course(**spec)`` without ``name``
    builds it."""

    kind: str
    value: float
    second: Optional[float]
    background: Literal["flat", "rough"]
    seed: int
    name: str

def course(
    kind: str,
    value: float,
    second: Optional[float] = None,
    background: Literal["flat", "rough"] = "flat",
    seed: int = 0,
    params: Optional[_PathLike] = None,
    tiles: Optional[_PathLike] = None,
) -> Terrain:
    """One benchmark course, the terrain ``terraingen course --kind KIND --value VALUE
    [--second S] [--background B] [--seed N] [--params FILE] [--tiles DIR]`` writes; its
    ``save`` writes the same files (default stem: the course's name). Kinds: overhanging,
    obstacle, combined, tilted_pitch, tilted_roll, narrow_opening, procedural."""

def courses(
    which: Union[None, str, Sequence[str]] = None,
    background: Literal["flat", "rough"] = "flat",
    seed: int = 0,
    params: Optional[_PathLike] = None,
) -> List[_CourseSpec]:
    """The courses of ``which`` (``"all"``, the default: 73; ``"paper"``: 30; a kind or a
    list of kinds) in the order ``course --all`` writes and ``eval --courses`` runs them."""

def write_courses(
    out: _PathLike,
    which: Union[None, str, Sequence[str]] = None,
    formats: Optional[_Formats] = None,
    background: Literal["flat", "rough"] = "flat",
    seed: int = 0,
    params: Optional[_PathLike] = None,
    tiles: Optional[_PathLike] = None,
    resolution: float = 0.05,
    voxel_size: float = 0.1,
    y_up: bool = False,
) -> Dict[str, Any]:
    """Writes every course of ``which`` and ``manifest.json`` into ``out``, all or nothing,
    as ``terraingen course --all`` does (default formats ``obj,meta``); returns the
    manifest."""

def batch_seed(seed: int, index: int) -> int:
    """The seed of terrain ``index`` of a batch with seed ``seed``."""

def batch(
    count: int,
    seed: int,
    out: _PathLike,
    formats: Optional[_Formats] = None,
    levels: Optional[int] = None,
    shard: Union[None, str, Tuple[int, int]] = None,
    jobs: Optional[int] = None,
    grid: Optional[Tuple[int, int]] = None,
    tile_size: Optional[float] = None,
    overhangs: Optional[bool] = None,
    config: Union[None, Dict[str, Any], _PathLike] = None,
    tiles: Optional[_PathLike] = None,
    resolution: float = 0.05,
    voxel_size: float = 0.1,
    y_up: bool = False,
) -> List[Dict[str, Any]]:
    """Writes terrains ``0..count`` (or a shard's) into ``out`` exactly as ``terraingen batch``
    does (files, ``batch.json``, manifest; resumes an interrupted run); returns the manifest
    entries sorted by index. Releases the GIL."""

def merge(dir: _PathLike) -> str:
    """Joins a finished sharded batch's manifests into ``manifest.jsonl`` (``terraingen
    merge``); returns its path."""

def _from_recipe(recipe: str) -> Terrain:
    """Makes a pickled terrain again from its recipe (JSON); used by ``Terrain.__reduce__``."""

@final
class VecEnv:
    """N environments of the evaluation harness stepped in Rust (``eval::env::VecEnv``); the
    engine under ``terraingen.gym.ConfinedNavVecEnv``. Outputs go into arrays allocated once
    (``buffers()``), written in place by ``reset`` and ``step`` with the GIL released.
    ``training`` is the JSON of the training terrains' config (``seed``, ``grid``,
    ``tile_size``, ``levels``, ``level``, ``episodes_per_terrain``: episodes in a row per
    terrain, default 1; ``overhangs``: the ``OverhangConfig`` of the terrains)."""

    def __new__(
        cls,
        num_envs: int,
        config: Optional[str] = None,
        courses: Optional[str] = None,
        courses_name: Optional[str] = None,
        background: str = "flat",
        course_seed: int = 0,
        seed: Optional[int] = None,
        training: Optional[str] = None,
    ) -> "VecEnv": ...
    @property
    def num_envs(self) -> int:
        """Number of environments."""
    @property
    def course_count(self) -> int:
        """Number of courses (0 for training terrains)."""
    @property
    def observations(self) -> List[str]:
        """The observations returned, in the contract's names."""
    @property
    def reward_terms(self) -> List[str]:
        """The reward term names, in the columns of ``buffers()["terms"]``."""
    @property
    def outcome_names(self) -> List[str]:
        """Outcome names by code (``buffers()["outcome"]``; -1 while an episode runs)."""
    def action_bounds(self) -> Tuple[List[float], List[float]]:
        """The command's lower and upper bounds (vx, vy, yaw rate, roll, pitch, height)."""
    def config_json(self) -> str:
        """The config as JSON."""
    def buffers(self) -> Dict[str, Any]:
        """The output arrays, written in place by ``reset`` and ``step``."""
    def reset(self, seed: Optional[int] = None) -> None:
        """Starts every env's next episode and writes the first observations."""
    def step(self, actions: npt.NDArray[np.float32]) -> None:
        """Steps every env with ``actions`` (float32, num_envs × 6), autoresetting ended
        episodes in the same step."""
    def last_results(self) -> List[Optional[Dict[str, Any]]]:
        """The last finished episode of each env as a dict, or None."""
    def origins(self) -> List[Tuple[Optional[int], int, int]]:
        """Where each env's current episode comes from: (course or None, trial, level)."""
