"""Command calibration: the operator's command -> the command the network is given.

Every v6 policy walks a command with a steady shortfall that is nearly the same offset at
every speed (v6b: lateral 0.04 / 0.06 / 0.08 / 0.10 m/s -> 0.015 / 0.031 / 0.052 / 0.075,
yaw 0.1 / 0.2 / 0.3 rad/s -> 0.03 / 0.12 / 0.24) and a yaw rate that grows with the lateral
speed (0.1 m/s left turns it at -0.024 rad/s). The network does reach the commanded
velocities, at larger commands. A :class:`CommandMap` is the inverse of that response,
fitted in simulation on commands and robots apart from the sweep's: each axis through
piecewise-linear maps of itself (alone, beside each other moving axis, beside both, per
the signs of the others), plus a piecewise-linear offset of each other axis's command (to
cancel the yaw and the sideways drift under pure translation) and one beside both others
(the yaw of a diagonal walk, which is not the sum of its forward and sideways parts).
The map is baked into the exported ONNX in front of the network (:func:`calibrated_onnx`),
so the file keeps the observation contract (slice 6:9 is the operator's command) and a
third party sees the calibrated behaviour with nothing to add.

The fit is a damped fixed-point iteration: hold every fitting command with the current
map, measure the achieved body velocity (nominal robot and randomised robots, averaged),
move each knot by ``step x (commanded - achieved)``. Each sign has knots of its own: the
robot is left-right symmetric, the trained network only nearly so (v6e strafes 0.1 m/s
right at 0.091 and left at 0.087 m/s), and the map evens that out too.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import pathlib
from typing import Callable, Mapping

import numpy as np

from training.config import CalibrationConfig

LOG = logging.getLogger('training.calibrate')

AXES = ('vx', 'vy', 'wz')
MAP_FORM = 2
"""The form of :class:`CommandMap` (1: session 21's, 2: with ``cross``): ``make train``
fits a run's map again when it changes."""


@dataclasses.dataclass(frozen=True)
class PiecewiseLinear:
    """``y(x)``: linear between ``knots`` (increasing), constant beyond the ends."""

    knots: tuple[float, ...]
    values: tuple[float, ...]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return np.interp(x, self.knots, self.values)

    def to_dict(self) -> dict:
        return {'knots': list(self.knots), 'values': [round(float(v), 6) for v in self.values]}

    @classmethod
    def from_dict(cls, data: dict) -> 'PiecewiseLinear':
        return cls(tuple(data['knots']), tuple(data['values']))


def _torch_maps(maps: list[PiecewiseLinear], x):
    """``maps[m](x[:, m])`` for every ``m`` at once, (N, M): a clip, then the first
    segment's line plus one ``relu`` per interior knot weighted by its change of slope,
    batched over the maps (a few graph nodes in an ONNX export, whatever the count of
    maps and knots)."""
    import torch

    def tensor(rows) -> 'torch.Tensor':
        return torch.tensor(rows, dtype=x.dtype)
    width = max(len(f.knots) for f in maps) - 2
    slopes = [[(f.values[i + 1] - f.values[i]) / (f.knots[i + 1] - f.knots[i])
               for i in range(len(f.knots) - 1)] for f in maps]
    interior = tensor([list(f.knots[1:-1]) + [0.0] * (width - len(f.knots) + 2) for f in maps])
    bends = tensor([[b - a for a, b in zip(sl, sl[1:])] + [0.0] * (width - len(sl) + 1)
                    for sl in slopes])
    first = tensor([f.knots[0] for f in maps])
    xc = torch.minimum(torch.maximum(x, first), tensor([f.knots[-1] for f in maps]))
    line = tensor([f.values[0] for f in maps]) + tensor([sl[0] for sl in slopes]) * (xc - first)
    return line + (torch.relu(xc.unsqueeze(2) - interior) * bends).sum(dim=2)


def _signed_knots(levels: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(sorted({0.0, *levels, *(-v for v in levels)}))


def _identity(levels: tuple[float, ...]) -> PiecewiseLinear:
    knots = _signed_knots(levels)
    return PiecewiseLinear(knots, knots)


def _zero_like(f: PiecewiseLinear) -> PiecewiseLinear:
    return PiecewiseLinear(f.knots, tuple(0.0 for _ in f.knots))


def _zero(levels: tuple[float, ...]) -> PiecewiseLinear:
    return _zero_like(_identity(levels))


PAIRS: tuple[tuple[int, int], ...] = tuple((i, j) for i in range(3) for j in range(3) if i != j)
"""(axis, other axis): the order of :class:`CommandMap`'s ``offset`` maps."""
SIGNS = (1, -1)
BESIDE: tuple[tuple[int, int, int], ...] = tuple((i, j, sj) for i, j in PAIRS for sj in SIGNS)
"""(axis, other axis, its sign): the keys of :class:`CommandMap`'s ``beside`` maps."""
BOTH: tuple[tuple[int, int, int], ...] = tuple((i, sj, sk) for i in range(3) for sj in SIGNS
                                               for sk in SIGNS)
"""(axis, sign of the first other axis, sign of the second): the keys of ``both``."""
CROSS: tuple[tuple[int, int], ...] = tuple((i, sk) for i in range(3) for sk in SIGNS)
"""(axis, sign of the second other axis): the keys of ``cross``, offsets over the first."""


def _others(i: int) -> tuple[int, int]:
    j, k = (a for a in range(3) if a != i)
    return j, k


def _sign_name(sign: int) -> str:
    return '+' if sign > 0 else '-'


def _beside_name(i: int, j: int, sj: int) -> str:
    return f'{AXES[i]}|{AXES[j]}{_sign_name(sj)}'


def _both_name(i: int, sj: int, sk: int) -> str:
    j, k = _others(i)
    return f'{AXES[i]}|{AXES[j]}{_sign_name(sj)}{AXES[k]}{_sign_name(sk)}'


def _cross_name(i: int, sk: int) -> str:
    j, k = _others(i)
    return f'{AXES[i]}<{AXES[j]}|{AXES[k]}{_sign_name(sk)}'


Term = tuple[int, PiecewiseLinear, int, tuple[str, ...]]
"""(axis it adds to, map, axis it reads, factor names): one of ``CommandMap.terms``."""


def _factors(s: list, pos: list, minimum: Callable, maximum: Callable) -> dict:
    """The weights' factors by name (``CommandMap.terms``) from the activities ``s`` and
    ``pos`` (1 where an axis's command is positive): ``+a``/``-a`` the sign selectors of
    axis ``a``; per axis ``i`` with others ``j, k``: ``min{i}``, ``1-max{i}`` and
    ``s{j}-min{i}``, ``s{k}-min{i}`` (the activity square's triangle weights)."""
    factors = {}
    for a in range(3):
        factors[f'+{a}'], factors[f'-{a}'] = pos[a], 1 - pos[a]
    for i in range(3):
        j, k = _others(i)
        low, high = minimum(s[j], s[k]), maximum(s[j], s[k])
        factors[f'min{i}'], factors[f'1-max{i}'] = low, 1 - high
        factors[f's{j}-min{i}'], factors[f's{k}-min{i}'] = s[j] - low, s[k] - low
    return factors


@dataclasses.dataclass(frozen=True)
class CommandMap:
    """The operator's ``(vx, vy, wz)`` -> the network's.

    Axis ``i`` goes through ``alone[i]`` when it is the only one commanded, through
    ``beside[(i, j, sign c_j)]`` once axis ``j`` moves too and through ``both[(i, sign
    c_j, sign c_k)]`` once both other axes move (the shortfall of a small command is that
    of a gait that barely moves: a robot already walking forward strafes 0.05 m/s without
    it; the network walks forward beside a strafe slower than beside a turn, and a
    tripod gait strafes along one diagonal better than along the other, so each case has
    a map of its own). With ``s_j = clip(|c_j| / blend_j, 0, 1)`` the maps are the
    corners of the square ``(s_j, s_k)``, interpolated linearly over its two triangles:
    weight ``min(s_j, s_k)`` on ``both``, ``s_j - min`` on ``beside`` j, ``1 - max`` on
    ``alone`` (continuous where a sign flips: the weight of its maps is 0 there). Each
    axis also gets an offset of each other axis's command (``offset[(i, j)](c_j)``): the
    yaw a strafe turns with, the sideways drift of a straight walk; and once both others
    move, an offset over the first other axis per the second's sign (``cross[(i, sign
    c_k)](c_j)``, weight ``min(s_j, s_k)``): the yaw of a diagonal walk, the sideways
    drift of a walk that turns. A map without ``cross`` (an older JSON) reads as zeros.
    """

    alone: tuple[PiecewiseLinear, PiecewiseLinear, PiecewiseLinear]
    beside: Mapping[tuple[int, int, int], PiecewiseLinear]
    both: Mapping[tuple[int, int, int], PiecewiseLinear]
    offset: Mapping[tuple[int, int], PiecewiseLinear]
    cross: Mapping[tuple[int, int], PiecewiseLinear]
    blend: tuple[float, float, float]

    @classmethod
    def identity(cls, cfg: CalibrationConfig) -> 'CommandMap':
        levels = (cfg.vx_levels, cfg.vy_levels, cfg.wz_levels)
        maps = (_identity(levels[0]), _identity(levels[1]), _identity(levels[2]))
        return cls(maps, {key: maps[key[0]] for key in BESIDE},
                   {key: maps[key[0]] for key in BOTH},
                   {(i, j): _zero(levels[j]) for i, j in PAIRS},
                   {(i, sk): _zero(levels[_others(i)[0]]) for i, sk in CROSS}, cfg.blend)

    def activity(self, command: np.ndarray) -> np.ndarray:
        """(N, 3) ``s_i``: how far each axis moves, 1 from ``blend_i`` on."""
        return np.clip(np.abs(command) / np.asarray(self.blend), 0.0, 1.0)

    def __call__(self, command: np.ndarray) -> np.ndarray:
        """The map in numpy, written out as the class docstring says (the fit's form;
        ``torch`` evaluates the same sum as ``terms``)."""
        c = np.atleast_2d(np.asarray(command, dtype=np.float64))
        s = self.activity(c).T
        pos = [(c[:, i] > 0).astype(np.float64) for i in range(3)]

        def signed(sign: int, p):
            return p if sign > 0 else 1 - p
        out = []
        for i in range(3):
            j, k = _others(i)
            x = c[:, i]
            both = np.minimum(s[j], s[k])
            beside_j = sum(signed(sj, pos[j]) * self.beside[(i, j, sj)](x) for sj in SIGNS)
            beside_k = sum(signed(sk, pos[k]) * self.beside[(i, k, sk)](x) for sk in SIGNS)
            beside_both = sum(signed(sj, pos[j]) * signed(sk, pos[k])
                              * self.both[(i, sj, sk)](x) for sj in SIGNS for sk in SIGNS)
            cross = sum(signed(sk, pos[k]) * self.cross[(i, sk)](c[:, j]) for sk in SIGNS)
            out.append((1 - np.maximum(s[j], s[k])) * self.alone[i](x)
                       + (s[j] - both) * beside_j + (s[k] - both) * beside_k
                       + both * (beside_both + cross)
                       + self.offset[(i, j)](c[:, j]) + self.offset[(i, k)](c[:, k]))
        return np.stack(out, axis=1).reshape(np.shape(command))

    def terms(self) -> list[Term]:
        """The map as a sum of weighted maps: (axis it adds to, map, axis it reads, names
        of the factors whose product weighs it, see ``_factors``), as in ``_combine``."""
        def sign(axis: int, s: int) -> str:
            return f'{_sign_name(s)}{axis}'
        terms: list[Term] = []
        for i in range(3):
            j, k = _others(i)
            terms.append((i, self.alone[i], i, (f'1-max{i}',)))
            terms += [(i, self.beside[(i, o, so)], i, (f's{o}-min{i}', sign(o, so)))
                      for o in (j, k) for so in SIGNS]
            terms += [(i, self.both[(i, sj, sk)], i, (f'min{i}', sign(j, sj), sign(k, sk)))
                      for sj in SIGNS for sk in SIGNS]
            terms += [(i, self.cross[(i, sk)], j, (f'min{i}', sign(k, sk))) for sk in SIGNS]
            terms += [(i, self.offset[(i, o)], o, ()) for o in (j, k)]
        return terms

    def torch(self, command):
        """The same map as ``terms`` in batched torch operations (what the ONNX export
        traces: ~40 graph nodes; one clip-and-relu chain per map cost ~1300 nodes and
        ~0.4 ms a step in onnxruntime, ten times the network's inference)."""
        import torch

        cols = [command[:, i:i + 1] for i in range(3)]
        s = [torch.clamp(torch.abs(c) / b, 0.0, 1.0) for c, b in zip(cols, self.blend)]
        pos = [(c > 0).to(command.dtype) for c in cols]
        factors = _factors(s, pos, torch.minimum, torch.maximum)
        names = ['', *factors]
        table = torch.cat([torch.ones_like(cols[0]), *factors.values()], dim=1)
        terms = self.terms()
        index = torch.tensor([[names.index(n) for n in (*t[3], '', '', '')[:3]] for t in terms])
        weight = table[:, index[:, 0]] * table[:, index[:, 1]] * table[:, index[:, 2]]
        reads = torch.tensor([t[2] for t in terms])
        values = _torch_maps([t[1] for t in terms], command[:, reads])
        assign = torch.zeros(len(terms), 3, dtype=command.dtype)
        assign[torch.arange(len(terms)), torch.tensor([t[0] for t in terms])] = 1.0
        return (weight * values) @ assign

    def to_json(self) -> str:
        return json.dumps({'alone': [f.to_dict() for f in self.alone],
                           'beside': {_beside_name(*key): self.beside[key].to_dict()
                                      for key in BESIDE},
                           'both': {_both_name(*key): self.both[key].to_dict() for key in BOTH},
                           'offset': {f'{AXES[i]}<{AXES[j]}': self.offset[(i, j)].to_dict()
                                      for i, j in PAIRS},
                           'cross': {_cross_name(*key): self.cross[key].to_dict()
                                     for key in CROSS},
                           'blend': list(self.blend)})

    @classmethod
    def from_json(cls, text: str) -> 'CommandMap':
        d = json.loads(text)
        if not isinstance(d.get('both'), dict):
            raise ValueError('a command map of an older form (one "moving" map per axis, or '
                             '"beside"/"both" maps without the other axes\' signs): its ONNX '
                             'file carries it in the graph, this reader does not')

        read = PiecewiseLinear.from_dict
        offset = {(i, j): read(d['offset'][f'{AXES[i]}<{AXES[j]}']) for i, j in PAIRS}
        cross = d.get('cross', {})
        return cls(tuple(read(f) for f in d['alone']),  # type: ignore[arg-type]
                   {key: read(d['beside'][_beside_name(*key)]) for key in BESIDE},
                   {key: read(d['both'][_both_name(*key)]) for key in BOTH},
                   offset,
                   {(i, sk): (read(cross[_cross_name(i, sk)]) if cross else
                              _zero_like(offset[(i, _others(i)[0])]))
                    for i, sk in CROSS},
                   tuple(d['blend']))


def fitting_commands(cfg: CalibrationConfig) -> np.ndarray:
    """(M, 3) commands: every axis at every fitting level,
    both signs, alone (first), beside each other axis at ``cfg.moving_with`` (both signs)
    and beside both of them (all four sign pairs)."""
    rows: list[np.ndarray] = []
    for stage in ('alone', 'beside', 'both'):
        for axis, levels in enumerate((cfg.vx_levels, cfg.vy_levels, cfg.wz_levels)):
            j, k = _others(axis)
            partners: dict[str, list[dict[int, float]]] = {
                'alone': [{}],
                'beside': [{o: sign} for o in (j, k) for sign in (1.0, -1.0)],
                'both': [{j: a, k: b} for a in (1.0, -1.0) for b in (1.0, -1.0)]}
            for level in levels:
                for sign in (1.0, -1.0):
                    for partner in partners[stage]:
                        c = np.zeros(3)
                        c[axis] = sign * level
                        for other, other_sign in partner.items():
                            c[other] = other_sign * cfg.moving_with[other]
                        rows.append(c)
    return np.array(rows)


def _update(f: PiecewiseLinear, at: np.ndarray, error: np.ndarray, step: float,
            limit: float) -> PiecewiseLinear:
    """Move the knots by ``step x`` the errors measured at ``at``, each error shared
    between the two knots around it by its interpolation weights (a weighted mean per
    knot)."""
    knots = np.array(f.knots)
    values = np.array(f.values)
    x = np.clip(np.asarray(at, dtype=np.float64), knots[0], knots[-1])
    j = np.clip(np.searchsorted(knots, x, side='right') - 1, 0, len(knots) - 2)
    w = (x - knots[j]) / (knots[j + 1] - knots[j])
    num, den = np.zeros(len(knots)), np.zeros(len(knots))
    np.add.at(num, j, (1 - w) * error)
    np.add.at(den, j, 1 - w)
    np.add.at(num, j + 1, w * error)
    np.add.at(den, j + 1, w)
    moved = den > 1e-9
    values[moved] += step * num[moved] / den[moved]
    return PiecewiseLinear(f.knots, tuple(np.clip(values, -limit, limit)))


Measure = Callable[['CommandMap', np.ndarray], np.ndarray]


def fit(measure: Measure, cfg: CalibrationConfig) -> tuple[CommandMap, list[dict]]:
    """Fit the map; ``measure(map, commands)`` returns the achieved (M, 3) velocities."""
    cmap = CommandMap.identity(cfg)
    commands = fitting_commands(cfg)
    alone = np.count_nonzero(commands, axis=1) == 1
    history = []
    for it in range(cfg.iterations):
        achieved = measure(cmap, commands)
        err = commands - achieved
        within = np.abs(err) <= np.maximum(0.1 * np.abs(commands), (0.01, 0.01, 0.03))
        history.append({'iteration': it, 'within': round(float(within.all(axis=1).mean()), 4),
                        'within_alone': round(float(within[alone].all(axis=1).mean()), 4),
                        'mean_abs_error': np.abs(err).mean(axis=0).round(4).tolist()})
        LOG.info('calibration %d: %.0f %% of the fitting commands within tolerance (%.0f %% '
                 'alone), mean |error| %s', it, 100 * history[-1]['within'],
                 100 * history[-1]['within_alone'], history[-1]['mean_abs_error'])
        # Every axis of every command that moves it corrects the map that command used
        # on it: alone, beside one other fully moving axis or beside both (the commands in
        # between follow from those); the axes a command leaves at zero correct their
        # offsets (beside both others: ``cross``, over the rows that sweep the first of them).
        # Axis 3 - i - j is the one that is neither i nor j.
        s = cmap.activity(commands)
        moving = commands != 0

        def moved(f: PiecewiseLinear, rows: np.ndarray, i: int, at: int) -> PiecewiseLinear:
            """``f`` moved by axis ``i``'s errors over ``rows``, at axis ``at``'s command."""
            return _update(f, commands[rows, at], err[rows, i], cfg.step, cfg.limits[i])
        sign = np.sign(commands)

        def crossed(f: PiecewiseLinear, i: int, sk: int) -> PiecewiseLinear:
            """``f`` (axis ``i``'s offset beside both others, axis ``k`` of sign ``sk``)
            moved by the rows that sweep axis ``j`` beside ``k``, each error over the
            weight ``min(s_j, s_k)`` the offset had there."""
            j, k = _others(i)
            rows = (~moving[:, i] & moving[:, j] & (sign[:, k] == sk)
                    & np.isclose(np.abs(commands[:, k]), cfg.moving_with[k]))
            weight = np.minimum(s[rows, j], s[rows, k])
            return _update(f, commands[rows, j], err[rows, i] / weight, cfg.step, cfg.limits[i])
        cmap = CommandMap(
            tuple(moved(cmap.alone[i], alone & moving[:, i], i, i)  # type: ignore[arg-type]
                  for i in range(3)),
            {(i, j, sj): moved(cmap.beside[(i, j, sj)], moving[:, i] & (s[:, j] >= 1)
                               & (sign[:, j] == sj) & (s[:, 3 - i - j] == 0), i, i)
             for i, j, sj in BESIDE},
            {(i, sj, sk): moved(cmap.both[(i, sj, sk)], moving[:, i]
                                & np.all(s[:, list(_others(i))] >= 1, axis=1)
                                & np.all(sign[:, list(_others(i))] == (sj, sk), axis=1), i, i)
             for i, sj, sk in BOTH},
            {(i, j): moved(cmap.offset[(i, j)], alone & moving[:, j], i, j) for i, j in PAIRS},
            {(i, sk): crossed(cmap.cross[(i, sk)], i, sk) for i, sk in CROSS},
            cfg.blend)
    return cmap, history


def with_map(policy, cmap: CommandMap):
    """The batch policy function ``policy`` given the mapped command (numpy, for fitting)."""
    from hexapod_policy.observation import SLICE_COMMAND, ObservationSpec

    scale = np.asarray(ObservationSpec().command_scale, dtype=np.float32)

    def act(obs: np.ndarray) -> np.ndarray:
        mapped = obs.copy()
        mapped[:, SLICE_COMMAND] = cmap(obs[:, SLICE_COMMAND] / scale) * scale
        return policy(mapped)
    return act


def simulated_measure(policy, cfg: CalibrationConfig) -> Measure:
    """``measure`` over MuJoCo: the nominal robot and ``cfg.robots`` randomised ones."""
    from training.tracking import hold_commands

    def measure(cmap: CommandMap, commands: np.ndarray) -> np.ndarray:
        act = with_map(policy, cmap)
        nominal = hold_commands(act, commands, hold_s=cfg.hold_s, seed=cfg.seed).achieved
        rand = hold_commands(act, np.repeat(commands, cfg.robots, axis=0), hold_s=cfg.hold_s,
                             randomized=True, noise=True, seed=cfg.seed + 1).achieved
        return blend_robots(nominal, rand, cfg)
    return measure


def blend_robots(nominal: np.ndarray, randomized: np.ndarray,
                 cfg: CalibrationConfig) -> np.ndarray:
    """(M, 3) what the fit calls achieved: ``nominal`` (M, 3) and the mean of
    ``randomized`` (M x robots, 3, consecutive per command) weighed by
    ``cfg.nominal_weight``."""
    mean = randomized.reshape(len(nominal), cfg.robots, 3).mean(axis=1)
    if cfg.nominal_weight == 0.5:  # the form every earlier fit used, bit for bit
        return 0.5 * (nominal + mean)
    return cfg.nominal_weight * nominal + (1.0 - cfg.nominal_weight) * mean


def _map_module(cmap: CommandMap):
    """obs -> obs with the command slice mapped (physical units in between), as torch."""
    import torch

    from hexapod_policy.observation import SLICE_COMMAND, ObservationSpec

    class MapObservation(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.register_buffer('scale', torch.tensor(ObservationSpec().command_scale,
                                                       dtype=torch.float32)[None, :])

        def forward(self, obs):
            command = obs[:, SLICE_COMMAND] / self.scale
            mapped = cmap.torch(command) * self.scale
            return torch.cat([obs[:, :SLICE_COMMAND.start], mapped,
                              obs[:, SLICE_COMMAND.stop:]], dim=1)
    return MapObservation().eval()


def fitted_range(cfg: CalibrationConfig) -> tuple[float, float, float]:
    """The largest |command| per axis the map was fitted at: the operator's range of a
    calibrated file (past it the map only extrapolates)."""
    return (max(cfg.vx_levels), max(cfg.vy_levels), max(cfg.wz_levels))


def calibrated_onnx(policy_path: pathlib.Path, cmap: CommandMap, out: pathlib.Path,
                    extra: dict[str, str] | None = None,
                    command_limit: tuple[float, float, float] | None = None) -> pathlib.Path:
    """Write ``policy_path``'s network with ``cmap`` in front of it to ``out``: the same
    input ``obs`` [1, 65] and output ``actions``, the same contract metadata, plus
    ``training.command_map`` (the map as JSON) and ``extra``. With ``command_limit`` the
    file's ``hexapod.command_limit`` (what ``policy_node`` clamps ``cmd_vel`` to) becomes
    the smaller of it and the network's own: a network trained past the operator's range
    gives the map headroom, and the operator is still held to the range the map was
    fitted over."""
    import tempfile

    import onnx
    import torch
    from onnx import compose

    from hexapod_policy.contract import TrainedFor
    from hexapod_policy.observation import OBS_DIM

    policy = onnx.load(str(policy_path))
    opset = next(o.version for o in policy.opset_import if o.domain in ('', 'ai.onnx'))
    with tempfile.TemporaryDirectory() as tmp:
        front_path = pathlib.Path(tmp) / 'map.onnx'
        torch.onnx.export(_map_module(cmap), (torch.zeros(1, OBS_DIM),), str(front_path),
                          opset_version=opset, input_names=['obs'],
                          output_names=['obs_mapped'], dynamo=False)
        front = onnx.load(str(front_path))
    front.ir_version = policy.ir_version
    merged = compose.merge_models(front, policy, io_map=[('obs_mapped', 'obs')],
                                  prefix2='policy/')
    merged.graph.input[0].name = 'obs'
    assert merged.graph.output[0].name == 'policy/actions'
    _rename_output(merged, 'policy/actions', 'actions')
    metadata = {prop.key: prop.value for prop in policy.metadata_props}
    trained = TrainedFor.from_metadata(metadata)
    if trained is not None and command_limit is not None:
        vx, vy, wz = (min(t, c) for t, c in zip(trained.command_limit, command_limit))
        metadata.update(dataclasses.replace(trained, command_limit=(vx, vy, wz)).to_metadata())
    del merged.metadata_props[:]
    for key, value in metadata.items():
        merged.metadata_props.add(key=key, value=value)
    for key, value in {'training.command_map': cmap.to_json(), **(extra or {})}.items():
        merged.metadata_props.add(key=key, value=value)
    onnx.checker.check_model(merged)
    out.parent.mkdir(parents=True, exist_ok=True)
    onnx.save(merged, str(out))
    return out


def _rename_output(model, old: str, new: str) -> None:
    for node in model.graph.node:
        node.output[:] = [new if o == old else o for o in node.output]
    for output in model.graph.output:
        if output.name == old:
            output.name = new


def calibrate_file(source: pathlib.Path, target: pathlib.Path, cfg: CalibrationConfig,
                   contract) -> dict:
    """Fit a map to the policy file ``source`` and write it calibrated to ``target``;
    return the fit's record (history, wall time, map) for a JSON file beside it."""
    import time

    from training.tracking import onnx_policy

    started = time.perf_counter()
    cmap, history = fit(simulated_measure(onnx_policy(source, contract), cfg), cfg)
    calibrated_onnx(source, cmap, target, command_limit=fitted_range(cfg))
    wall = round(time.perf_counter() - started, 1)
    LOG.info('%s (%.0f s)', target, wall)
    return {'wall_s': wall, 'history': history, 'map': json.loads(cmap.to_json())}


def main(argv: list[str] | None = None) -> int:
    """``python -m training.calibrate MODEL --out DIR``: fit a map to any policy file,
    write the calibrated ONNX, the map and the fit's history, then the sweep of it."""
    import argparse

    from training.config import EnvConfig, default_config
    from training.export import contract_for
    from training.sweep import run_sweep, write
    from training.tracking import onnx_policy

    parser = argparse.ArgumentParser(prog='python -m training.calibrate',
                                     description=main.__doc__)
    parser.add_argument('model', type=pathlib.Path)
    parser.add_argument('--out', type=pathlib.Path, required=True)
    pipeline = default_config().calibration  # the map make train fits, limits and all
    parser.add_argument('--iterations', type=int, default=pipeline.iterations)
    parser.add_argument('--robots', type=int, default=pipeline.robots)
    parser.add_argument('--nominal-weight', type=float, default=pipeline.nominal_weight)
    parser.add_argument('--no-sweep', action='store_true')
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format='%(asctime)s %(name)s: %(message)s',
                        datefmt='%H:%M:%S')
    try:
        cfg = dataclasses.replace(pipeline, iterations=args.iterations, robots=args.robots,
                                  nominal_weight=args.nominal_weight)
    except ValueError as exc:
        parser.error(str(exc))
    target = args.out / 'policy.onnx'
    record = calibrate_file(args.model, target, cfg, contract_for(EnvConfig()))
    (args.out / 'calibration.json').write_text(json.dumps(
        {'model': str(args.model), 'config': dataclasses.asdict(cfg), **record},
        indent=2) + '\n')
    if not args.no_sweep:
        report = run_sweep(onnx_policy(target, contract_for(EnvConfig())))
        report['model'] = str(target)
        write(report, args.out, title=f'{args.model.name} + command map')
        for name in ('nominal', 'randomized', 'rough'):
            r = report[name]
            LOG.info('%s: %d/%d within, ratios %s, yaw drift %.4f, mirror %.3f, falls %d, '
                     'stalls %d', name, r['points_within_mean'], r['points'],
                     {a: v['ratio'] for a, v in r['per_axis'].items()}, r['yaw_drift_max'],
                     r['mirror_worst'], r['falls'], r['stalls'])
    return 0


if __name__ == '__main__':
    import sys
    sys.exit(main())
