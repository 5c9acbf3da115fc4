"""``training.soup`` averages fine-tunes of one network and refuses other networks."""

import pathlib

import numpy as np
import onnx
import onnxruntime as ort
import pytest
from onnx import TensorProto, helper, numpy_helper

from training.soup import SoupError, average, main


def _linear(weight: np.ndarray, seed: str, rows: int = 2) -> onnx.ModelProto:
    """y = x @ W (x: [1, 3]) with a shape initializer beside it and a seed in metadata."""
    graph = helper.make_graph(
        [helper.make_node('MatMul', ['obs', 'W'], ['mm']),
         helper.make_node('Reshape', ['mm', 'shape'], ['actions'])],
        'policy', [helper.make_tensor_value_info('obs', TensorProto.FLOAT, [1, 3])],
        [helper.make_tensor_value_info('actions', TensorProto.FLOAT, [1, rows])],
        [numpy_helper.from_array(weight.astype(np.float32), 'W'),
         numpy_helper.from_array(np.array([1, rows], dtype=np.int64), 'shape')])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid('', 18)])
    model.ir_version = 9
    model.metadata_props.add(key='training.seed', value=seed)
    model.metadata_props.add(key='hexapod.obs_layout_version', value='1')
    return model


def test_the_soup_acts_as_the_mean_of_its_policies(tmp_path: pathlib.Path) -> None:
    rng = np.random.default_rng(0)
    weights = [rng.normal(size=(3, 2)) for _ in range(3)]
    paths = []
    for k, w in enumerate(weights):
        paths.append(tmp_path / f'p{k}.onnx')
        onnx.save(_linear(w, str(k + 1)), str(paths[-1]))
    out = tmp_path / 'soup' / 'policy.onnx'
    assert main([*map(str, paths), '--out', str(out)]) == 0
    x = np.array([[0.3, -1.2, 2.0]], dtype=np.float32)
    got = ort.InferenceSession(str(out)).run(None, {'obs': x})[0]
    np.testing.assert_allclose(got, x @ np.mean(weights, axis=0), rtol=1e-5)
    meta = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert meta['training.seed'] == '1+2+3' and meta['hexapod.obs_layout_version'] == '1'
    assert meta['training.soup'] == '../p0.onnx ../p1.onnx ../p2.onnx'  # no machine's paths


def test_policies_of_different_networks_are_refused(tmp_path: pathlib.Path) -> None:
    one = _linear(np.ones((3, 2)), '1')
    with pytest.raises(SoupError, match='W'):
        average([one, _linear(np.ones((3, 4)), '2', rows=4)])
    with pytest.raises(SoupError, match='at least two'):
        average([one])
    onnx.save(one, str(tmp_path / 'a.onnx'))
    onnx.save(_linear(np.ones((3, 4)), '2', rows=4), str(tmp_path / 'b.onnx'))
    assert main([str(tmp_path / 'a.onnx'), str(tmp_path / 'b.onnx'),
                 '--out', str(tmp_path / 'c.onnx')]) == 2
    assert not (tmp_path / 'c.onnx').exists()
