"""Training terrains: flat, or a grid of rough (and stair) tiles of rising difficulty.

A curriculum terrain is a grid of ``levels x columns`` square tiles. Row ``l`` holds
difficulty level ``l``: bumps whose peak-to-valley height grows linearly over
``TerrainConfig.rough_height`` (one heightfield), and, for ``kind='mixed'``, a share of the
columns (``TerrainConfig.stair_share``) pyramid stairs whose rise grows the same way.
Every tile is flat around its centre, where its robots spawn: at z = 0, so walking out of
a stair tile climbs, except on the share of stair tiles built the other way up
(``TerrainConfig.descent_share``: the landing on top, steps down to the edge at z = 0).

The stairs are box geoms with vertical risers, as in the evaluation courses: on the
heightfield (5 cm per sample) a riser was a 5 cm ramp that a foot slid up, and the first
policy trained on it stalled at the first real riser of ``scene_stairs_up.xml``. The
``elevation`` grid still holds the stairs' heights, so ``ground_height`` (numpy,
bilinear) serves the reward's height term without ray casts.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from hexapod_description.model import HFIELD_NAME, load_model, mjcf_path, rough_heightfield
from training.config import TerrainConfig

#: Side of a tile (m): an episode at the top speed covers 4 m, so 8 m keeps robots on it.
TILE_SIZE = 8.0
#: Heightfield resolution (m per sample).
RESOLUTION = 0.05
#: Stair tread (m); the rise per level is ``TerrainConfig.stair_rise``.
STAIR_TREAD = 0.28
#: Half-side of the flat square at a stair tile's centre (m).
STAIR_LANDING = 0.6
#: Steps of a stair tile from its landing to its edge (the last one reaches the edge).
STAIR_STEPS = int((TILE_SIZE / 2 - STAIR_LANDING) // STAIR_TREAD)


@dataclasses.dataclass
class Terrain:
    """A compiled training model and what the environment needs to know of its ground."""

    model: mujoco.MjModel
    levels: int  #: difficulty levels (rows); 1 for flat ground
    columns: int  #: tiles per level
    elevation: np.ndarray | None  #: (nrow, ncol) ground height (m); None for flat
    origin: np.ndarray  #: (2,) world x, y of elevation[0, 0]
    #: (levels, columns) height of each tile's spawn landing: 0 but on descent tiles
    landing: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((1, 1)))
    #: (columns,) the column's tiles are stairs climbed outward from their spawn landing
    climbing: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(1, dtype=bool))

    def landing_height(self, level: np.ndarray, column: np.ndarray) -> np.ndarray:
        """Height (N,) of the landing the robots of tiles (level, column) spawn on."""
        return self.landing[np.asarray(level), np.asarray(column)]

    def tile_center(self, level: np.ndarray, column: np.ndarray) -> np.ndarray:
        """World (x, y) of the centres of tiles (N, 2)."""
        if self.elevation is None:
            return np.zeros((np.size(level), 2))
        return _tile_center(self.levels, self.columns, level, column)

    def ground_height(self, xy: np.ndarray) -> np.ndarray:
        """Ground height (N,) under world points (N, 2), bilinear; 0 on flat ground."""
        if self.elevation is None:
            return np.zeros(xy.shape[0])
        nrow, ncol = self.elevation.shape
        fx = np.clip((xy[:, 0] - self.origin[0]) / RESOLUTION, 0, ncol - 1.000001)
        fy = np.clip((xy[:, 1] - self.origin[1]) / RESOLUTION, 0, nrow - 1.000001)
        j, i = fx.astype(np.int64), fy.astype(np.int64)
        tx, ty = fx - j, fy - i
        e = self.elevation
        return ((e[i, j] * (1 - tx) + e[i, j + 1] * tx) * (1 - ty)
                + (e[i + 1, j] * (1 - tx) + e[i + 1, j + 1] * tx) * ty)


def _tile_center(levels: int, columns: int, level, column) -> np.ndarray:
    x = (np.asarray(column) + 0.5 - columns / 2) * TILE_SIZE
    y = (np.asarray(level) + 0.5 - levels / 2) * TILE_SIZE
    return np.stack([x, y], axis=-1)


def _step_height(k, rise: float, descending: bool):
    """Top of step ``k`` (0: the landing, ``STAIR_STEPS``: the ring at the edge); ``k``
    an int or an array of them."""
    return (STAIR_STEPS - k if descending else k) * rise


def _stairs(n: int, rise: float, descending: bool = False) -> np.ndarray:
    """(n, n) heights of pyramid stairs in square rings around a flat centre: rising
    outward, or (``descending``) falling outward from a raised centre to z = 0."""
    coord = (np.arange(n) - (n - 1) / 2) * RESOLUTION
    ring = np.maximum(np.abs(coord)[:, None], np.abs(coord)[None, :])
    steps = np.minimum(np.ceil(np.maximum(ring - STAIR_LANDING, 0.0) / STAIR_TREAD),
                       STAIR_STEPS)
    return _step_height(steps, rise, descending)


def stair_boxes(center: np.ndarray, rise: float,
                descending: bool = False) -> list[tuple[np.ndarray, np.ndarray]]:
    """(half sizes, centre) of the boxes of one stair tile: per step a square frame of
    four boxes standing on z = 0, its top at the step's height (and, ``descending``, the
    landing as one box); the last step reaches the tile's edge. The heights match
    :func:`_stairs`."""
    boxes = []
    top = _step_height(0, rise, descending)
    if top > 0.0:
        boxes.append((np.array([STAIR_LANDING, STAIR_LANDING, top / 2]),
                      np.array([center[0], center[1], top / 2])))
    for k in range(1, STAIR_STEPS + 1):
        inner = STAIR_LANDING + (k - 1) * STAIR_TREAD
        outer = TILE_SIZE / 2 if k == STAIR_STEPS else inner + STAIR_TREAD
        height = _step_height(k, rise, descending)
        if height <= 0.0:
            continue
        half_w, mid, half_z = (outer - inner) / 2, (inner + outer) / 2, height / 2
        for sign in (-1.0, 1.0):
            boxes.append((np.array([outer, half_w, half_z]),
                          np.array([center[0], center[1] + sign * mid, half_z])))
            boxes.append((np.array([half_w, inner, half_z]),
                          np.array([center[0] + sign * mid, center[1], half_z])))
    return boxes


def _is_stairs(column: int, config: TerrainConfig) -> bool:
    """Whether a ``'mixed'`` level's ``column`` is stairs: the integer part of
    ``(column + 1) x stair_share`` steps up there, so the stairs spread evenly (for 0.5,
    columns 1 and 3 of 4)."""
    return config.kind == 'mixed' and _picked(column, config.stair_share)


def _picked(index: int, share: float) -> bool:
    """Whether item ``index`` of a row is among ``share`` of them, spread evenly."""
    # A guard: a share times an index that lands a rounding error under an integer
    # (not seen for k/3, k/6, k/10 or k/100 shares) still counts that integer.
    return int((index + 1) * share + 1e-9) > int(index * share + 1e-9)


def _is_descent(column: int, config: TerrainConfig) -> bool:
    """Whether a stair ``column`` is built the other way up: ``descent_share`` of the
    stair columns, spread evenly over them."""
    if not _is_stairs(column, config):
        return False
    index = sum(_is_stairs(c, config) for c in range(column))
    return _picked(index, config.descent_share)


def _at_level(level: int, levels: int, span: tuple[float, float]) -> float:
    """A (easiest, hardest) range read at ``level`` of ``levels``, linear between."""
    low, high = span
    return low + level / max(levels - 1, 1) * (high - low)


def _stair_rise(level: int, config: TerrainConfig) -> float:
    return _at_level(level, config.curriculum_levels, config.stair_rise)


def _tile(level: int, levels: int, column: int, config: TerrainConfig, n: int) -> np.ndarray:
    if _is_stairs(column, config):
        return _stairs(n, _stair_rise(level, config), _is_descent(column, config))
    height = _at_level(level, levels, config.rough_height)
    half = TILE_SIZE / 2
    field, spawn = rough_heightfield(n, n, (half, half), config.seed * 1000 + level * 31 + column)
    return height * (field - spawn)


def build_terrain(config: TerrainConfig) -> Terrain:
    """Compile the training model for ``config`` (flat, rough or mixed)."""
    if config.kind == 'flat':
        return Terrain(load_model('flat'), 1, 1, None, np.zeros(2))
    if config.kind not in ('rough', 'mixed'):
        raise ValueError(f"terrain kind must be 'flat', 'rough' or 'mixed', got {config.kind!r}")
    if config.columns < 1:
        raise ValueError(f'columns must be at least 1, got {config.columns}')
    low, high = config.stair_rise
    if not 0.0 <= low <= high:
        raise ValueError(f'stair_rise must be 0 <= easiest <= hardest, got {config.stair_rise}')
    for name in ('stair_share', 'descent_share'):
        if not 0.0 <= getattr(config, name) <= 1.0:
            raise ValueError(f'{name} must be in [0, 1], got {getattr(config, name)}')
    levels, columns = config.curriculum_levels, config.columns
    n = int(round(TILE_SIZE / RESOLUTION))
    rows = [np.concatenate([_tile(lv, levels, c, config, n) for c in range(columns)], axis=1)
            for lv in range(levels)]
    elevation = np.concatenate(rows, axis=0)
    # The heightfield is flat (0) under the stair tiles; their boxes stand on it.
    ground = elevation.copy()
    for c in range(columns):
        if _is_stairs(c, config):
            ground[:, c * n:(c + 1) * n] = 0.0
    low, high = float(ground.min()), float(ground.max())
    span = max(high - low, 1e-6)
    spec = mujoco.MjSpec.from_file(str(mjcf_path('rough')))
    hfield = spec.hfield(HFIELD_NAME)
    geom = spec.geom(HFIELD_NAME)
    nrow, ncol = elevation.shape
    hfield.nrow, hfield.ncol = nrow, ncol
    half_x, half_y = (ncol - 1) * RESOLUTION / 2, (nrow - 1) * RESOLUTION / 2
    hfield.size = [half_x, half_y, span, 0.1]
    hfield.userdata = ((ground - low) / span).astype(np.float32).ravel()
    geom.pos = [0.0, 0.0, low]
    for level in range(levels):
        rise = _stair_rise(level, config)
        for c in range(columns):
            if not _is_stairs(c, config) or rise <= 0.0:
                continue
            center = _tile_center(levels, columns, level, c)
            for k, (size, pos) in enumerate(stair_boxes(center, rise,
                                                        _is_descent(c, config))):
                spec.worldbody.add_geom(default=geom.classname, name=f'stairs_{level}_{c}_{k}',
                                        type=mujoco.mjtGeom.mjGEOM_BOX, size=size, pos=pos)
    landing = np.array([[_step_height(0, _stair_rise(lv, config), True)
                         if _is_descent(c, config) else 0.0 for c in range(columns)]
                        for lv in range(levels)])
    climbing = np.array([_is_stairs(c, config) and not _is_descent(c, config)
                         for c in range(columns)])
    return Terrain(spec.compile(), levels, columns, elevation, np.array([-half_x, -half_y]),
                   landing, climbing)
