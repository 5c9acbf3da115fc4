"""Run every ``benchmarks/bench_*.py`` and collect their JSON figures under ``out/bench/``.

A benchmark is a module of the ``benchmarks`` package with a
``main(out_dir: pathlib.Path) -> dict`` function; it measures, prints a short table and
returns its figures, which are written to ``out/bench/<name>.json``. Benchmarks are never
tests: nothing here asserts a time.

Every benchmark is imported as ``benchmarks.bench_<name>`` with the repository root on
``sys.path``, however this script is started (``python benchmarks/run_all.py``, what
``make bench`` runs, or ``python -m benchmarks.run_all``), so a benchmark imports the
repository's ``training`` package and the shared helpers (``from benchmarks import
processes``) the same way. One benchmark on its own: ``python -m benchmarks.bench_<name>``
from the repository root.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import pathlib
import sys
import time

LOG = logging.getLogger('bench')
HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent


def _load(path: pathlib.Path):
    """Import ``benchmarks/<stem>.py`` as ``benchmarks.<stem>``, the repository root on path."""
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    return importlib.import_module(f'{HERE.name}.{path.stem}')


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('names', nargs='*', help='benchmark names (default: all)')
    parser.add_argument('--out', type=pathlib.Path, default=pathlib.Path('out/bench'))
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format='%(name)s: %(message)s')
    args.out.mkdir(parents=True, exist_ok=True)
    paths = sorted(HERE.glob('bench_*.py'))
    if args.names:
        paths = [p for p in paths if p.stem.removeprefix('bench_') in args.names]
    failed = []
    for path in paths:
        name = path.stem.removeprefix('bench_')
        LOG.info('running %s', name)
        start = time.perf_counter()
        try:
            figures = _load(path).main(args.out)
        except Exception:  # a broken benchmark must not hide the others
            LOG.exception('benchmark %s failed', name)
            failed.append(name)
            continue
        figures['bench_wall_s'] = round(time.perf_counter() - start, 3)
        (args.out / f'{name}.json').write_text(json.dumps(figures, indent=2) + '\n')
        LOG.info('%s -> %s', name, args.out / f'{name}.json')
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
