"""The ONNX contract: metadata written by training, validation naming each mismatch."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import onnx
import onnxruntime as ort
import pytest

from hexapod_description.constants import DEFAULT_JOINT_POS, JOINT_NAMES, NUM_JOINTS
from hexapod_policy import contract as C
from hexapod_policy import testing
from hexapod_policy.observation import DEFAULT_SPEC, OBS_DIM, ObservationSpec
from hexapod_policy.runner import model_info_from_session
from hexapod_rtmg.params import RtmgParams

BASE = C.PolicyContract()


def session_info(model: onnx.ModelProto) -> C.ModelInfo:
    return model_info_from_session(ort.InferenceSession(model.SerializeToString(),
                                                        providers=['CPUExecutionProvider']))


def errors(model: onnx.ModelProto, expected: C.PolicyContract = BASE) -> list[str]:
    """Mismatches found in ``model``, checked the same through onnx and onnxruntime."""
    found = []
    for info in (C.model_info_from_proto(model), session_info(model)):
        try:
            C.validate(info, expected)
            found.append([])
        except C.ContractError as exc:
            found.append(exc.mismatches)
    assert found[0] == found[1]
    return found[0]


def test_a_model_written_with_the_contract_passes():
    model = testing.slice_copy_model(range(3))
    assert errors(model) == []
    stored = {p.key: p.value for p in model.metadata_props}
    assert set(C.METADATA_KEYS) <= set(stored)
    assert json.loads(stored[C.KEY_JOINT_NAMES]) == list(JOINT_NAMES)
    assert json.loads(stored[C.KEY_OBS_SCALE]) == DEFAULT_SPEC.scale_vector.tolist()


def test_contract_build_follows_the_spec():
    spec = ObservationSpec(joint_vel_scale=0.1, clip=5.0)
    built = C.PolicyContract.build(spec=spec, action_scale=2.0, gait_period=1.0)
    assert built.obs_scale == tuple(spec.scale_vector.tolist()) and built.obs_clip == 5.0
    assert built.action_scale == 2.0 and built.gait_period == 1.0
    assert built.default_joint_pos == tuple(DEFAULT_JOINT_POS.tolist())


def swapped() -> tuple[str, ...]:
    names = list(JOINT_NAMES)
    names[3], names[4] = names[4], names[3]
    return tuple(names)


CONTRACT_CHANGES = {
    'layout': (dict(layout_version='v0'), "observation layout version is 'v0'"),
    'joints': (dict(joint_names=swapped()),
               "joint order differs ('hexapod.joint_names'): #3: model 'lm_shoulder' != node "
               "'lm_base', #4: model 'lm_base' != node 'lm_shoulder'"),
    'few joints': (dict(joint_names=JOINT_NAMES[:17]), 'model has 17 joints, node 18'),
    'pose': (dict(default_joint_pos=tuple(DEFAULT_JOINT_POS + np.eye(NUM_JOINTS)[5] * 0.3)),
             "default pose differs ('hexapod.default_joint_pos'): lm_elbow: model 0.5 != "
             "node 0.2"),
    'scale': (dict(obs_scale=tuple(np.where(np.arange(OBS_DIM) == 30, 0.1,
                                            DEFAULT_SPEC.scale_vector))),
              "observation scale differs ('hexapod.obs_scale'): joint_vel[3]: model 0.1 != "
              "node 0.05"),
    'clip': (dict(obs_clip=5.0), "observation clip differs ('hexapod.obs_clip'): model 5 != "
             "node 100"),
    'action scale': (dict(action_scale=2.0), "action scale differs ('hexapod.action_scale')"),
    'torque limit': (dict(torque_limit=(3.0,) * NUM_JOINTS),
                     "torque limit differs ('hexapod.torque_limit'): lf_base: model 3 != node "
                     "3.8"),
    'control period': (dict(control_period=0.01), "control period differs"),
    'gait period': (dict(gait_period=1.2), "gait period differs ('hexapod.gait_period'): "
                    f"model 1.2 != node {RtmgParams().gait_period:.6g}"),
}


@pytest.mark.parametrize('case', list(CONTRACT_CHANGES))
def test_each_metadata_mismatch_is_named(case):
    change, message = CONTRACT_CHANGES[case]
    model = testing.slice_copy_model([], contract=dataclasses.replace(BASE, **change))
    found = errors(model)
    assert len(found) == 1 and message in found[0], found


def test_float32_rounding_is_not_a_mismatch():
    rounded = tuple(float(np.float32(v)) for v in DEFAULT_SPEC.scale_vector)
    model = testing.slice_copy_model([], contract=dataclasses.replace(BASE, obs_scale=rounded))
    assert errors(model) == []


TENSOR_PROBLEMS = {
    'input width': (testing.linear_model(np.zeros((NUM_JOINTS, 64))),
                    "input 'obs' has shape [1, 64], expected [1, 65]"),
    'input name': (testing.linear_model(np.zeros((NUM_JOINTS, OBS_DIM)), input_name='x'),
                   "input 'obs' missing (model has inputs ['x'])"),
    'output width': (testing.linear_model(np.zeros((12, OBS_DIM))),
                     "output 'actions' has shape [1, 12], expected [1, 18]"),
    'batch 4': (testing.linear_model(np.zeros((NUM_JOINTS, OBS_DIM)), batch=4),
                "input 'obs' has shape [4, 65], expected [1, 65]"),
}


@pytest.mark.parametrize('case', list(TENSOR_PROBLEMS))
def test_wrong_tensors_are_named(case):
    model, message = TENSOR_PROBLEMS[case]
    assert any(message in m for m in errors(model)), errors(model)


def test_a_symbolic_batch_dimension_is_accepted():
    model = testing.linear_model(np.zeros((NUM_JOINTS, OBS_DIM)), batch='N')
    assert errors(model) == []


def test_a_double_output_is_refused():
    info = C.model_info_from_proto(testing.slice_copy_model([]))
    double = dataclasses.replace(info, outputs=(C.TensorInfo('actions', (1, 18),
                                                             'tensor(double)'),))
    with pytest.raises(C.ContractError, match="output 'actions' has type tensor"):
        C.validate(double, BASE)


def test_two_inputs_are_refused():
    info = C.model_info_from_proto(testing.slice_copy_model([]))
    extra = C.TensorInfo('h', (1, 8), C.TENSOR_TYPE)
    two = dataclasses.replace(info, inputs=info.inputs + (extra,))
    with pytest.raises(C.ContractError, match='exactly one input'):
        C.validate(two, BASE)


@pytest.mark.parametrize('key, value, message', [
    (C.KEY_GAIT_PERIOD, 'not json', "metadata 'hexapod.gait_period' is not JSON"),
    (C.KEY_TORQUE_LIMIT, json.dumps([3.8] * 17), "'hexapod.torque_limit' has shape [17]"),
    (C.KEY_OBS_CLIP, json.dumps('big'), "metadata 'hexapod.obs_clip' is not numeric"),
    (C.KEY_ACTION_SCALE, 'NaN', "'hexapod.action_scale' holds non-finite values"),
    (C.KEY_JOINT_NAMES, json.dumps({'a': 1}), "'hexapod.joint_names' is not a list of names"),
])
def test_malformed_metadata_values_are_named(key, value, message):
    model = testing.with_metadata(testing.slice_copy_model([]), overrides={key: value})
    found = errors(model)
    assert len(found) == 1 and message in found[0], found


def test_every_problem_is_reported_at_once():
    model = testing.with_metadata(
        testing.linear_model(np.zeros((17, OBS_DIM)), contract=None),
        dataclasses.replace(BASE, joint_names=swapped(), gait_period=2.0),
        drop=[C.KEY_OBS_CLIP])
    with pytest.raises(C.ContractError) as info:
        C.validate(C.model_info_from_proto(model), BASE, source='policy.onnx')
    text = str(info.value)
    assert text.startswith('policy.onnx violates the policy contract: ')
    for part in ("output 'actions' has shape [1, 17]", 'joint order differs',
                 "metadata key 'hexapod.obs_clip' missing", 'gait period differs'):
        assert part in text
    assert len(info.value.mismatches) == 4


def test_a_model_without_metadata_lists_every_key():
    model = testing.slice_copy_model([], contract=None)
    found = errors(model)
    assert found == [f"metadata key '{key}' missing" for key in C.METADATA_KEYS]


def test_write_metadata_replaces_its_keys_and_keeps_others():
    model = testing.slice_copy_model([], contract=None)
    testing.with_metadata(model, None, overrides={'training.run': 'abc',
                                                  C.KEY_GAIT_PERIOD: '9.0'})
    C.write_metadata(model, BASE, extra={'training.iterations': '3000'})
    stored = {p.key: p.value for p in model.metadata_props}
    assert stored['training.run'] == 'abc' and stored['training.iterations'] == '3000'
    assert json.loads(stored[C.KEY_GAIT_PERIOD]) == RtmgParams().gait_period
    assert [p.key for p in model.metadata_props].count(C.KEY_GAIT_PERIOD) == 1
    with pytest.raises(ValueError, match='may not override'):
        C.write_metadata(model, BASE, extra={C.KEY_OBS_CLIP: '1'})


def test_numpy_values_are_written_as_plain_json_numbers():
    contract = C.PolicyContract(action_scale=np.float32(2.0),
                                torque_limit=tuple(np.full(NUM_JOINTS, 3.0, np.float32)))
    stored = contract.to_metadata()
    assert json.loads(stored[C.KEY_ACTION_SCALE]) == 2.0
    model = testing.slice_copy_model([], contract=contract)
    expected = C.PolicyContract.build(action_scale=2.0, torque_limit=[3.0] * NUM_JOINTS)
    assert errors(model, expected) == []


def test_trained_for_round_trips_and_is_optional():
    trained = C.TrainedFor(command_limit=(0.2, 0.1, 0.5), stall_torque=3.8,
                           no_load_speed=4.5, torque_speed_envelope=True)
    assert C.TrainedFor.from_metadata(trained.to_metadata()) == trained
    assert C.TrainedFor.from_metadata(BASE.to_metadata()) is None
    half = {C.KEY_COMMAND_LIMIT: trained.to_metadata()[C.KEY_COMMAND_LIMIT]}
    with pytest.raises(C.ContractError, match='servo_model'):
        C.TrainedFor.from_metadata(half)
    broken = {**trained.to_metadata(), C.KEY_SERVO_MODEL: '{"stall_torque": 3.8}'}
    with pytest.raises(C.ContractError, match='malformed'):
        C.TrainedFor.from_metadata(broken)
    with pytest.raises(ValueError):
        C.TrainedFor(command_limit=(0.2, -0.1, 0.5), stall_torque=3.8, no_load_speed=4.5,
                     torque_speed_envelope=True)
