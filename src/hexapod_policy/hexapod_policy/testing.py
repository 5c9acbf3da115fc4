"""Small ONNX policies built with onnx.helper (no torch), for tests and benchmarks.

They satisfy the contract of :mod:`hexapod_policy.contract` or break it on purpose:

* :func:`slice_copy_model` copies chosen observation entries to the actions, so a test
  reads the observation back through the torque topic;
* :func:`linear_model` and :func:`mlp_model` (the paper's 512-256-128 ELU actor, random
  weights) for arbitrary and realistic compute;
* :func:`nan_model` produces NaN actions; :func:`make_model` with other sizes or names
  gives wrong-shape models; :func:`with_metadata` writes a (possibly wrong) contract.
"""

from __future__ import annotations

import os
from typing import Mapping, Sequence, TypedDict, Unpack

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from hexapod_policy.contract import (INPUT_NAME, OUTPUT_NAME, PolicyContract, TrainedFor,
                                     write_metadata)
from hexapod_policy.observation import ACTION_DIM, OBS_DIM

#: Opset and IR version every onnxruntime >= 1.16 runs.
OPSET = 17
IR_VERSION = 9
#: The contract the builders write unless given another (or None for no metadata).
DEFAULT_CONTRACT = PolicyContract()


class ModelShape(TypedDict, total=False):
    """The keywords of :func:`make_model` that :func:`linear_model` passes on."""

    input_name: str
    output_name: str
    batch: int | str
    out_type: int


def make_model(nodes: Sequence[onnx.NodeProto], initializers: Sequence[onnx.TensorProto],
               *, in_dim: int = OBS_DIM, out_dim: int = ACTION_DIM,
               input_name: str = INPUT_NAME, output_name: str = OUTPUT_NAME,
               batch: int | str = 1, out_type: int = TensorProto.FLOAT) -> onnx.ModelProto:
    """Wrap ``nodes`` (reading ``input_name``, writing ``output_name``) into a checked model."""
    graph = helper.make_graph(
        list(nodes), 'hexapod_test_policy',
        [helper.make_tensor_value_info(input_name, TensorProto.FLOAT, [batch, in_dim])],
        [helper.make_tensor_value_info(output_name, out_type, [batch, out_dim])],
        list(initializers))
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid('', OPSET)],
                              producer_name='hexapod_policy.testing')
    model.ir_version = IR_VERSION
    onnx.checker.check_model(model)
    return model


def with_metadata(model: onnx.ModelProto, contract: PolicyContract | None = DEFAULT_CONTRACT,
                  overrides: Mapping[str, str] | None = None,
                  drop: Sequence[str] = (),
                  trained_for: TrainedFor | None = None) -> onnx.ModelProto:
    """Write ``contract`` (and ``trained_for``) into ``model``, then replace ``overrides``
    and delete ``drop`` keys."""
    if contract is not None:
        write_metadata(model, contract, trained_for=trained_for)
    entries = {p.key: p.value for p in model.metadata_props}
    entries.update(overrides or {})
    for key in drop:
        entries.pop(key, None)
    del model.metadata_props[:]
    for key, value in entries.items():
        prop = model.metadata_props.add()
        prop.key, prop.value = key, value
    return model


def linear_model(weight: np.ndarray, bias: np.ndarray | None = None,
                 contract: PolicyContract | None = DEFAULT_CONTRACT,
                 **shape: Unpack[ModelShape]) -> onnx.ModelProto:
    """``actions = obs @ weight.T + bias`` for ``weight`` (out_dim, in_dim)."""
    weight = np.asarray(weight, dtype=np.float32)
    out_dim, in_dim = weight.shape
    bias = np.zeros(out_dim, dtype=np.float32) if bias is None else np.asarray(bias, np.float32)
    nodes = [helper.make_node('Gemm', [shape.get('input_name', INPUT_NAME), 'W', 'B'],
                              [shape.get('output_name', OUTPUT_NAME)], transB=1)]
    inits = [numpy_helper.from_array(weight, 'W'), numpy_helper.from_array(bias, 'B')]
    model = make_model(nodes, inits, in_dim=in_dim, out_dim=out_dim, **shape)
    return model if contract is None else with_metadata(model, contract)


def slice_copy_model(indices: Sequence[int], gain: float = 1.0,
                     contract: PolicyContract | None = DEFAULT_CONTRACT) -> onnx.ModelProto:
    """``actions[j] = gain * obs[indices[j]]``; actions past ``len(indices)`` are zero."""
    if len(indices) > ACTION_DIM:
        raise ValueError(f'at most {ACTION_DIM} indices, got {len(indices)}')
    weight = np.zeros((ACTION_DIM, OBS_DIM), dtype=np.float32)
    for j, index in enumerate(indices):
        weight[j, index] = gain
    return linear_model(weight, contract=contract)


def nan_model(contract: PolicyContract | None = DEFAULT_CONTRACT) -> onnx.ModelProto:
    """A contract-valid model whose every action is NaN."""
    return linear_model(np.zeros((ACTION_DIM, OBS_DIM)), np.full(ACTION_DIM, np.nan),
                        contract=contract)


def mlp_model(hidden: Sequence[int] = (512, 256, 128), seed: int = 0,
              contract: PolicyContract | None = DEFAULT_CONTRACT) -> onnx.ModelProto:
    """The paper's actor shape, OBS_DIM -> hidden (ELU) -> ACTION_DIM, random weights."""
    rng = np.random.default_rng(seed)
    sizes = [OBS_DIM, *hidden, ACTION_DIM]
    nodes, inits = [], []
    x = INPUT_NAME
    for layer, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        w = (rng.standard_normal((n_in, n_out)) / np.sqrt(n_in)).astype(np.float32)
        inits += [numpy_helper.from_array(w, f'W{layer}'),
                  numpy_helper.from_array(np.zeros(n_out, np.float32), f'B{layer}')]
        last = layer == len(sizes) - 2
        y = OUTPUT_NAME if last else f'h{layer}'
        nodes.append(helper.make_node('Gemm', [x, f'W{layer}', f'B{layer}'],
                                      [y if last else f'z{layer}']))
        if not last:
            nodes.append(helper.make_node('Elu', [f'z{layer}'], [y], alpha=1.0))
        x = y
    model = make_model(nodes, inits)
    return model if contract is None else with_metadata(model, contract)


def save_model(model: onnx.ModelProto, path: str | os.PathLike) -> str:
    """Serialise ``model`` to ``path`` and return the path as a string."""
    onnx.save_model(model, os.fspath(path))
    return os.fspath(path)
