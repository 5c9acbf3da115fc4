"""The ONNX policy contract (docs/design.md §4): tensor names and shapes plus metadata keys.

A policy file is only usable by ``policy_node`` if it was trained against the same
observation layout, joint order, default pose, scales, action scale, torque limits and
timing as the node runs with. Training writes those facts into the model's
``metadata_props`` with :func:`write_metadata`; the node reads them back and
:func:`validate` raises :class:`ContractError` naming every mismatch, so a wrong file
is refused at start-up instead of driving motors with a misread observation.

Every metadata value is a JSON string. Imports no rclpy and no onnxruntime: the model
description is a :class:`ModelInfo`, built from an ``onnx.ModelProto`` here or from an
onnxruntime session by ``runner``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any, Mapping, Sequence

import numpy as np

from hexapod_description.constants import DEFAULT_JOINT_POS, JOINT_NAMES, TORQUE_LIMIT
from hexapod_policy.observation import (
    ACTION_DIM, DEFAULT_SPEC, OBS_DIM, OBS_LAYOUT_VERSION, OBS_SLICES, ObservationSpec)
from hexapod_rtmg.params import RtmgParams

_RTMG_GAIT_PERIOD = RtmgParams().gait_period

INPUT_NAME = 'obs'
OUTPUT_NAME = 'actions'
#: Element type of both tensors, as onnxruntime spells it.
TENSOR_TYPE = 'tensor(float)'

_PREFIX = 'hexapod.'
KEY_LAYOUT_VERSION = _PREFIX + 'obs_layout_version'
KEY_JOINT_NAMES = _PREFIX + 'joint_names'
KEY_DEFAULT_JOINT_POS = _PREFIX + 'default_joint_pos'
KEY_OBS_SCALE = _PREFIX + 'obs_scale'
KEY_OBS_CLIP = _PREFIX + 'obs_clip'
KEY_ACTION_SCALE = _PREFIX + 'action_scale'
KEY_TORQUE_LIMIT = _PREFIX + 'torque_limit'
KEY_CONTROL_PERIOD = _PREFIX + 'control_period'
KEY_GAIT_PERIOD = _PREFIX + 'gait_period'
#: Every key the node requires, in the order mismatches are reported.
METADATA_KEYS: tuple[str, ...] = (
    KEY_LAYOUT_VERSION, KEY_JOINT_NAMES, KEY_DEFAULT_JOINT_POS, KEY_OBS_SCALE,
    KEY_TORQUE_LIMIT, KEY_OBS_CLIP, KEY_ACTION_SCALE, KEY_CONTROL_PERIOD, KEY_GAIT_PERIOD)

#: Optional keys (policy v6 on): what the policy was trained for, read by ``policy_node``
#: instead of its parameters. A file without them keeps working with the parameters.
KEY_COMMAND_LIMIT = _PREFIX + 'command_limit'
KEY_SERVO_MODEL = _PREFIX + 'servo_model'
TRAINED_FOR_KEYS: tuple[str, ...] = (KEY_COMMAND_LIMIT, KEY_SERVO_MODEL)

#: Relative tolerance of float comparisons (training may round through float32).
RTOL = 1e-6
ATOL = 1e-9

#: onnx TensorProto.FLOAT, kept numeric so this module does not need onnx to import.
_ONNX_FLOAT = 1


class ContractError(ValueError):
    """The model does not match the node's contract; ``mismatches`` lists each problem."""

    def __init__(self, mismatches: Sequence[str], source: str = 'model') -> None:
        self.mismatches = list(mismatches)
        self.source = source
        super().__init__(f'{source} violates the policy contract: ' + '; '.join(self.mismatches))


@dataclasses.dataclass(frozen=True)
class TensorInfo:
    """Name, shape (int, or a str/None for a symbolic dimension) and element type."""

    name: str
    shape: tuple[int | str | None, ...]
    elem_type: str


@dataclasses.dataclass(frozen=True)
class ModelInfo:
    """What the contract needs to know about a model, independent of how it was loaded."""

    inputs: tuple[TensorInfo, ...]
    outputs: tuple[TensorInfo, ...]
    metadata: Mapping[str, str]


@dataclasses.dataclass(frozen=True)
class PolicyContract:
    """The facts a policy and the node that runs it must agree on."""

    #: ``observation.OBS_LAYOUT_VERSION`` the policy was trained with.
    layout_version: str = OBS_LAYOUT_VERSION
    #: Joint order of the observation and action vectors.
    joint_names: tuple[str, ...] = JOINT_NAMES
    #: Pose subtracted from joint positions in the observation (rad).
    default_joint_pos: tuple[float, ...] = tuple(DEFAULT_JOINT_POS.tolist())
    #: Per-dimension observation scale (OBS_DIM,).
    obs_scale: tuple[float, ...] = tuple(DEFAULT_SPEC.scale_vector.tolist())
    #: Observation clip.
    obs_clip: float = DEFAULT_SPEC.clip
    #: ``tau = clip(action_scale * a, -torque_limit, torque_limit)`` (N m per unit).
    action_scale: float = 1.0
    #: Per-joint torque limit (N m).
    torque_limit: tuple[float, ...] = tuple(TORQUE_LIMIT.tolist())
    #: Policy step (s).
    control_period: float = 0.02
    #: Gait-clock cycle (s), by default the RTMG's.
    gait_period: float = _RTMG_GAIT_PERIOD

    @classmethod
    def build(cls, *, spec: ObservationSpec = DEFAULT_SPEC, action_scale: float = 1.0,
              torque_limit: Sequence[float] | np.ndarray = TORQUE_LIMIT,
              control_period: float = 0.02,
              gait_period: float = _RTMG_GAIT_PERIOD) -> 'PolicyContract':
        """A contract for ``spec`` and the given action and timing settings."""
        return cls(obs_scale=tuple(float(v) for v in spec.scale_vector), obs_clip=spec.clip,
                   action_scale=float(action_scale),
                   torque_limit=tuple(float(v) for v in torque_limit),
                   control_period=float(control_period), gait_period=float(gait_period))

    def to_metadata(self) -> dict[str, str]:
        """The ``metadata_props`` entries (key -> JSON string) describing this contract."""
        def floats(values: Sequence[float]) -> list[float]:
            return [float(v) for v in values]  # numpy scalars are not JSON

        values: dict[str, Any] = {
            KEY_LAYOUT_VERSION: str(self.layout_version),
            KEY_JOINT_NAMES: [str(n) for n in self.joint_names],
            KEY_DEFAULT_JOINT_POS: floats(self.default_joint_pos),
            KEY_OBS_SCALE: floats(self.obs_scale),
            KEY_OBS_CLIP: float(self.obs_clip),
            KEY_ACTION_SCALE: float(self.action_scale),
            KEY_TORQUE_LIMIT: floats(self.torque_limit),
            KEY_CONTROL_PERIOD: float(self.control_period),
            KEY_GAIT_PERIOD: float(self.gait_period),
        }
        return {key: json.dumps(value) for key, value in values.items()}


@dataclasses.dataclass(frozen=True)
class TrainedFor:
    """What a policy was trained for, beyond the contract it must match exactly.

    ``command_limit`` is the largest |vx|, |vy|, |wz| of the training commands (the node
    clamps commands to it); the servo model is the torque path training simulated:
    ``tau = clip(action_scale * a, +-torque_limit)``, then, when ``torque_speed_envelope``,
    clipped to ``[clip(stall * (-1 - qd / w0), -stall, 0), clip(stall * (1 - qd / w0),
    0, stall)]`` with ``stall = stall_torque`` and ``w0 = no_load_speed``.
    """

    command_limit: tuple[float, float, float]  #: m/s, m/s, rad/s
    stall_torque: float  #: N m
    no_load_speed: float  #: rad/s
    torque_speed_envelope: bool  #: the envelope was applied in training

    def __post_init__(self) -> None:
        values = (*self.command_limit, self.stall_torque, self.no_load_speed)
        if len(self.command_limit) != 3 or not all(
                isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            raise ValueError(f'trained-for values must be finite numbers: {self}')
        if min(self.command_limit) < 0.0 or self.stall_torque <= 0.0 or self.no_load_speed <= 0:
            raise ValueError(f'command limits must be >= 0 and the servo model > 0: {self}')

    def to_metadata(self) -> dict[str, str]:
        """The optional ``metadata_props`` entries (key -> JSON string)."""
        return {
            KEY_COMMAND_LIMIT: json.dumps({'vx': float(self.command_limit[0]),
                                           'vy': float(self.command_limit[1]),
                                           'wz': float(self.command_limit[2])}),
            KEY_SERVO_MODEL: json.dumps({'stall_torque': float(self.stall_torque),
                                         'no_load_speed': float(self.no_load_speed),
                                         'torque_speed_envelope':
                                             bool(self.torque_speed_envelope)}),
        }

    @classmethod
    def from_metadata(cls, metadata: Mapping[str, str]) -> 'TrainedFor | None':
        """Read the optional keys; None when the file has neither (an older policy).

        Raises:
            ContractError: one key without the other, or a malformed value.
        """
        present = [k for k in TRAINED_FOR_KEYS if k in metadata]
        if not present:
            return None
        problems: list[str] = []
        if len(present) != len(TRAINED_FOR_KEYS):
            problems.append(f'metadata has {present} but not '
                            f'{sorted(set(TRAINED_FOR_KEYS) - set(present))}')
            raise ContractError(problems)
        limit = _decode(metadata, KEY_COMMAND_LIMIT, problems)
        servo = _decode(metadata, KEY_SERVO_MODEL, problems)
        try:
            result = cls(command_limit=(float(limit['vx']), float(limit['vy']),
                                        float(limit['wz'])),
                         stall_torque=float(servo['stall_torque']),
                         no_load_speed=float(servo['no_load_speed']),
                         torque_speed_envelope=bool(servo['torque_speed_envelope']))
        except (TypeError, KeyError, ValueError) as exc:
            problems.append(f"metadata '{KEY_COMMAND_LIMIT}'/'{KEY_SERVO_MODEL}' malformed "
                            f'({exc!r}): {metadata.get(KEY_COMMAND_LIMIT)!r}, '
                            f'{metadata.get(KEY_SERVO_MODEL)!r}')
            raise ContractError(problems) from exc
        if problems:
            raise ContractError(problems)
        return result


def write_metadata(model: Any, contract: PolicyContract,
                   extra: Mapping[str, str] | None = None,
                   trained_for: TrainedFor | None = None) -> Any:
    """Write ``contract`` (and optional free-form ``extra`` entries) into an onnx.ModelProto.

    Existing entries with the same keys are replaced; others are kept. Returns ``model``.
    """
    entries = dict(contract.to_metadata())
    if trained_for is not None:
        entries.update(trained_for.to_metadata())
    if extra:
        clash = set(extra) & set(entries)
        if clash:
            raise ValueError(f'extra metadata may not override contract keys: {sorted(clash)}')
        entries.update(extra)
    kept = [(p.key, p.value) for p in model.metadata_props if p.key not in entries]
    del model.metadata_props[:]
    for key, value in kept + sorted(entries.items()):
        prop = model.metadata_props.add()
        prop.key, prop.value = key, value
    return model


def model_info_from_proto(model: Any) -> ModelInfo:
    """Describe an onnx.ModelProto (graph inputs that are initialisers are skipped)."""
    initialisers = {t.name for t in model.graph.initializer}

    def tensor(value_info: Any) -> TensorInfo:
        ttype = value_info.type.tensor_type
        dims = tuple(d.dim_value if d.HasField('dim_value') else (d.dim_param or None)
                     for d in ttype.shape.dim)
        elem = TENSOR_TYPE if ttype.elem_type == _ONNX_FLOAT else f'elem_type {ttype.elem_type}'
        return TensorInfo(value_info.name, dims, elem)

    return ModelInfo(
        inputs=tuple(tensor(v) for v in model.graph.input if v.name not in initialisers),
        outputs=tuple(tensor(v) for v in model.graph.output),
        metadata={p.key: p.value for p in model.metadata_props})


def _check_tensor(kind: str, tensors: Sequence[TensorInfo], name: str, width: int,
                  problems: list[str]) -> None:
    """Append to ``problems`` unless ``tensors`` has ``name`` shaped [1, width] float32."""
    names = [t.name for t in tensors]
    if name not in names:
        problems.append(f"{kind} '{name}' missing (model has {kind}s {names})")
        return
    info = tensors[names.index(name)]
    shape_ok = (len(info.shape) == 2 and info.shape[1] == width
                and (info.shape[0] == 1 or not isinstance(info.shape[0], int)))
    if not shape_ok:
        problems.append(f"{kind} '{name}' has shape {list(info.shape)}, expected [1, {width}]")
    if info.elem_type != TENSOR_TYPE:
        problems.append(f"{kind} '{name}' has type {info.elem_type}, expected float32")


def _decode(metadata: Mapping[str, str], key: str, problems: list[str]) -> Any:
    """JSON-decode ``metadata[key]``; record a problem and return None when impossible."""
    if key not in metadata:
        problems.append(f"metadata key '{key}' missing")
        return None
    try:
        return json.loads(metadata[key])
    except json.JSONDecodeError as exc:
        problems.append(f"metadata '{key}' is not JSON ({exc.msg}): {metadata[key]!r}")
        return None


def _number_list(value: Any, key: str, length: int | None,
                 problems: list[str]) -> np.ndarray | None:
    """``value`` as a float vector (or scalar when ``length`` is None), else a problem."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        problems.append(f"metadata '{key}' is not numeric: {value!r}")
        return None
    expected_shape = () if length is None else (length,)
    if arr.shape != expected_shape:
        problems.append(f"metadata '{key}' has shape {list(arr.shape)}, "
                        f"expected {list(expected_shape) or 'a number'}")
        return None
    if not np.all(np.isfinite(arr)):
        problems.append(f"metadata '{key}' holds non-finite values")
        return None
    return arr


def _obs_dim_name(index: int) -> str:
    """``'joint_vel[3]'`` for observation dimension 30, for mismatch messages."""
    for name, sl in OBS_SLICES.items():
        if sl.start <= index < sl.stop:
            return f'{name}[{index - sl.start}]'
    return f'obs[{index}]'


def _compare_vector(key: str, what: str, got: np.ndarray, want: Sequence[float],
                    label: Any, problems: list[str]) -> None:
    """Record each element of ``got`` that differs from ``want``, labelled by ``label(i)``."""
    want_arr = np.asarray(want, dtype=np.float64)
    bad = np.flatnonzero(~np.isclose(got, want_arr, rtol=RTOL, atol=ATOL))
    if bad.size:
        detail = ', '.join(f'{label(i)}: model {got[i]:.6g} != node {want_arr[i]:.6g}'
                           for i in bad[:6])
        more = f' (+{bad.size - 6} more)' if bad.size > 6 else ''
        problems.append(f"{what} differs ('{key}'): {detail}{more}")


def _check_metadata(metadata: Mapping[str, str], expected: PolicyContract,
                    problems: list[str]) -> None:
    """Append a message to ``problems`` for every metadata entry that disagrees."""
    version = _decode(metadata, KEY_LAYOUT_VERSION, problems)
    if version is not None and version != expected.layout_version:
        problems.append(f"observation layout version is {version!r}, node expects "
                        f"{expected.layout_version!r} ('{KEY_LAYOUT_VERSION}')")
    names = _decode(metadata, KEY_JOINT_NAMES, problems)
    if names is not None:
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            problems.append(f"metadata '{KEY_JOINT_NAMES}' is not a list of names: {names!r}")
        elif tuple(names) != tuple(expected.joint_names):
            diff = [f'#{i}: model {m!r} != node {n!r}' for i, (m, n)
                    in enumerate(zip(names, expected.joint_names)) if m != n]
            if len(names) != len(expected.joint_names):
                diff.append(f'model has {len(names)} joints, node {len(expected.joint_names)}')
            problems.append(f"joint order differs ('{KEY_JOINT_NAMES}'): " + ', '.join(diff[:6]))

    def joint_label(index: int) -> str:
        return expected.joint_names[index]

    vectors = (
        (KEY_DEFAULT_JOINT_POS, 'default pose', expected.default_joint_pos, joint_label),
        (KEY_OBS_SCALE, 'observation scale', expected.obs_scale, _obs_dim_name),
        (KEY_TORQUE_LIMIT, 'torque limit', expected.torque_limit, joint_label),
    )
    for key, what, want, label in vectors:
        raw = _decode(metadata, key, problems)
        got = None if raw is None else _number_list(raw, key, len(want), problems)
        if got is not None:
            _compare_vector(key, what, got, want, label, problems)
    scalars = (
        (KEY_OBS_CLIP, 'observation clip', expected.obs_clip),
        (KEY_ACTION_SCALE, 'action scale', expected.action_scale),
        (KEY_CONTROL_PERIOD, 'control period', expected.control_period),
        (KEY_GAIT_PERIOD, 'gait period', expected.gait_period),
    )
    for key, what, ref in scalars:
        raw = _decode(metadata, key, problems)
        got = None if raw is None else _number_list(raw, key, None, problems)
        if got is not None and not math.isclose(float(got), ref, rel_tol=RTOL, abs_tol=ATOL):
            problems.append(f"{what} differs ('{key}'): model {float(got):.6g} != node {ref:.6g}")


def validate(info: ModelInfo, expected: PolicyContract, source: str = 'model') -> None:
    """Raise :class:`ContractError` listing every way ``info`` disagrees with ``expected``."""
    problems: list[str] = []
    if len(info.inputs) != 1:
        problems.append(f'model must have exactly one input, has {[t.name for t in info.inputs]}')
    _check_tensor('input', info.inputs, INPUT_NAME, OBS_DIM, problems)
    _check_tensor('output', info.outputs, OUTPUT_NAME, ACTION_DIM, problems)
    _check_metadata(info.metadata, expected, problems)
    if problems:
        raise ContractError(problems, source)
