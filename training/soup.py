"""Average the weights of policies fine-tuned from one parent (a "model soup").

Stage 3 is a short fine-tune of one stage-2 network, and two seeds of one config end
4-10 % apart in their weights (v6w against v7d, per layer) but 45 points apart on the
stair ascent: the seed, not the config, decides what one run measures. Fine-tunes of one
parent stay in one basin, so their mean is a policy too, and it measures the config
rather than one seed's luck. The files must hold the same graph (every initializer the
same name, shape and type); the result keeps the first file's graph and contract
metadata, with ``training.seed`` listing the seeds and ``training.soup`` the sources
(relative to the soup's folder, so the file names no machine's paths).

``python -m training.soup A.onnx B.onnx [...] --out SOUP.onnx``; calibrate the result with
``python -m training.calibrate SOUP.onnx --out DIR`` as ``make train`` does a network.
"""

from __future__ import annotations

import argparse
import logging
import os
import pathlib
import sys
from typing import Sequence

import numpy as np
import onnx
from onnx import numpy_helper

LOG = logging.getLogger('training.soup')


class SoupError(ValueError):
    """The files are not fine-tunes of one network (different graphs)."""


def _initializers(model: onnx.ModelProto) -> dict[str, np.ndarray]:
    return {init.name: numpy_helper.to_array(init) for init in model.graph.initializer}


def average(models: Sequence[onnx.ModelProto]) -> onnx.ModelProto:
    """The first model with every floating-point initializer replaced by the mean over
    ``models``; integer initializers (shapes, indices) must agree and are kept."""
    if len(models) < 2:
        raise SoupError(f'a soup needs at least two policies, got {len(models)}')
    tables = [_initializers(m) for m in models]
    first = tables[0]
    for k, other in enumerate(tables[1:], start=2):
        if set(other) != set(first):
            raise SoupError(f'policy {k} has initializers {sorted(set(other) ^ set(first))} '
                            f'that policy 1 has not (or the other way round)')
        for name, value in first.items():
            if other[name].shape != value.shape or other[name].dtype != value.dtype:
                raise SoupError(f'{name}: policy {k} has {other[name].dtype} '
                                f'{other[name].shape}, policy 1 {value.dtype} {value.shape}')
            if value.dtype.kind != 'f' and not np.array_equal(other[name], value):
                raise SoupError(f'{name}: the integer initializer differs in policy {k}')
    soup = onnx.ModelProto()
    soup.CopyFrom(models[0])
    for init in soup.graph.initializer:
        value = first[init.name]
        if value.dtype.kind == 'f':
            mean = np.mean([t[init.name] for t in tables], axis=0).astype(value.dtype)
            init.CopyFrom(numpy_helper.from_array(mean, init.name))
    return soup


def _metadata(model: onnx.ModelProto) -> dict[str, str]:
    return {p.key: p.value for p in model.metadata_props}


def soup_files(paths: Sequence[pathlib.Path], out: pathlib.Path) -> pathlib.Path:
    """Average the policies at ``paths`` into ``out`` (see the module docstring)."""
    models = [onnx.load(str(p)) for p in paths]
    soup = average(models)
    seeds = '+'.join(_metadata(m).get('training.seed', '?') for m in models)
    sources = ' '.join(os.path.relpath(p, out.parent) for p in paths)
    stamped = {'training.seed': seeds, 'training.soup': sources}
    kept = [p for p in soup.metadata_props if p.key not in stamped]
    del soup.metadata_props[:]
    soup.metadata_props.extend(kept)
    for key, value in stamped.items():
        soup.metadata_props.add(key=key, value=value)
    onnx.checker.check_model(soup)
    out.parent.mkdir(parents=True, exist_ok=True)
    onnx.save(soup, str(out))
    LOG.info('%s: the mean of %d policies (seeds %s)', out, len(models), seeds)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format='%(asctime)s %(name)s: %(message)s',
                        datefmt='%H:%M:%S')
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('models', type=pathlib.Path, nargs='+')
    parser.add_argument('--out', type=pathlib.Path, required=True)
    args = parser.parse_args(argv)
    try:
        soup_files(args.models, args.out)
    except (SoupError, OSError, onnx.checker.ValidationError) as exc:
        LOG.error('%s', exc)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
