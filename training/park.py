"""Carry an unfinished training run across sessions: its resumable state in, and out of, git.

A session ends at its time limit and the next one starts on a fresh machine without
``runs/``. ``save`` copies what ``make train`` needs to resume a run (the run config, each
stage's recorded config, history, summary, exported ONNX, TensorBoard log, ``final.pt`` or
the newest checkpoint) into a folder that can be committed; ``restore`` puts it back, and
``make train`` then resumes where the run stopped (it refuses if the config changed).

    python -m training.park save runs/train training/parked/v6b
    python -m training.park restore training/parked/v6b runs/train
"""

from __future__ import annotations

import argparse
import logging
import pathlib
import shutil
import sys

LOG = logging.getLogger('training.park')
#: Files of a stage folder that a resumed run needs or reports from.
STAGE_FILES = ('stage_config.json', 'history.csv', 'summary.json', 'policy.onnx', 'final.pt')


def _checkpoint_number(path: pathlib.Path) -> int:
    return int(path.stem.split('_')[1])


def save(run_dir: pathlib.Path, dest: pathlib.Path) -> list[pathlib.Path]:
    """Copy the resumable state of ``run_dir`` into ``dest`` (replaced); return the files."""
    if not (run_dir / 'config.json').is_file():
        raise FileNotFoundError(f'{run_dir} holds no training run (no config.json)')
    if dest.exists():
        shutil.rmtree(dest)
    dest.mkdir(parents=True)
    copied = [pathlib.Path(shutil.copy2(run_dir / 'config.json', dest))]
    for stage in sorted(p for p in run_dir.iterdir() if (p / 'stage_config.json').is_file()):
        out = dest / stage.name
        out.mkdir()
        names = [n for n in STAGE_FILES if (stage / n).is_file()]
        checkpoints = sorted(stage.glob('model_*.pt'), key=_checkpoint_number)
        if 'final.pt' not in names and checkpoints:
            names.append(checkpoints[-1].name)
        copied += [pathlib.Path(shutil.copy2(stage / n, out)) for n in names]
        if (stage / 'tb').is_dir():
            shutil.copytree(stage / 'tb', out / 'tb')
            copied += sorted((out / 'tb').iterdir())
    return copied


def restore(src: pathlib.Path, run_dir: pathlib.Path) -> None:
    """Put a parked run back as ``run_dir`` (which must not hold another run)."""
    if (run_dir / 'config.json').exists():
        raise FileExistsError(f'{run_dir} already holds a run; move it away first')
    shutil.copytree(src, run_dir, dirs_exist_ok=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m training.park', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('action', choices=('save', 'restore'))
    parser.add_argument('source', type=pathlib.Path)
    parser.add_argument('dest', type=pathlib.Path)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format='%(name)s: %(message)s')
    if args.action == 'save':
        files = save(args.source, args.dest)
        size = sum(f.stat().st_size for f in files) / 1e6
        LOG.info('parked %d files (%.1f MB) of %s in %s', len(files), size, args.source,
                 args.dest)
    else:
        restore(args.source, args.dest)
        LOG.info('restored %s as %s: make train resumes it', args.source, args.dest)
    return 0


if __name__ == '__main__':
    sys.exit(main())
