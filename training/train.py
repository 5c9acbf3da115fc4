"""``make train``: stage 1 (flat, DecAP, imitation) then stage 2 (rough), export, evaluate.

Resumable: a stage with ``final.pt`` is done and skipped; a stage with checkpoints
continues from the last one; stage 2 starts from stage 1's final weights. Each stage
records its config (``stage_config.json``); a stage whose config has changed since is
neither skipped nor resumed (the run stops and names the fields) until ``--restart``
discards it and the stages after it. Each stage exports ``policy.onnx`` (checked
against torch to 1e-5). With ``TrainConfig.soup_seeds`` the last stage is trained again
from the same weights with each further seed (``<stage>_seed<N>``) and the seeds' networks
are averaged (``soup/policy.onnx``). The command map is fitted to the last network
(``calibration/``). ``--ship`` evaluates that policy and installs it as
``hexapod_policy/models/policy.onnx`` with a sidecar ``policy.json`` (config, seeds,
command, revision, training time, evaluation, speed).

    python -m training.train                 # the full curriculum (runs/train)
    python -m training.train --smoke         # seconds-long run of both stages (runs/smoke)
    python -m training.train --restart stage2  # retrain stage 2 on the finished stage 1
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import pathlib
import shutil
import subprocess
import sys
import time
from typing import Any

import numpy as np
import onnx

from hexapod_policy.contract import TrainedFor
from training.config import EnvConfig, StageConfig, TrainConfig, default_config
from training.export import (EXPORT_TOLERANCE, contract_for, export_actor, max_export_error,
                             trained_for)

LOG = logging.getLogger('training')
REPO = pathlib.Path(__file__).resolve().parents[1]
SHIP_DIR = REPO / 'src' / 'hexapod_policy' / 'hexapod_policy' / 'models'


def git_revision() -> str:
    """The commit the run was trained from (with a ``-dirty`` mark)."""
    try:
        rev = subprocess.run(['git', 'describe', '--always', '--dirty'], cwd=REPO,
                             capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        rev = 'unknown'
    return rev


class StageConfigMismatch(RuntimeError):
    """A stage's recorded config differs from the one it would be resumed or skipped with."""


def _differences(a: object, b: object, prefix: str = '') -> list[str]:
    """Dotted paths where two JSON-like trees differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for k in sorted(set(a) | set(b))
                for d in _differences(a.get(k), b.get(k), f'{prefix}{k}.')]
    return [] if a == b else [prefix.rstrip('.')]


def _default_paths(obj: Any, prefix: str = '') -> set[str]:
    """Dotted paths of the dataclass fields of ``obj`` that hold their declared default."""
    paths: set[str] = set()
    for field in dataclasses.fields(obj):
        value, path = getattr(obj, field.name), f'{prefix}{field.name}'
        if dataclasses.is_dataclass(value):
            paths |= _default_paths(value, path + '.')
        elif field.default is not dataclasses.MISSING and value == field.default:
            paths.add(path)
        elif (field.default_factory is not dataclasses.MISSING
              and value == field.default_factory()):
            paths.add(path)
    return paths


def _recorded(tree: Any, path: str) -> bool:
    """Whether the recorded JSON tree has the dotted ``path``."""
    for key in path.split('.'):
        if not isinstance(tree, dict) or key not in tree:
            return False
        tree = tree[key]
    return True


def check_stage_config(stage: StageConfig, stage_dir: pathlib.Path) -> None:
    """Record the stage's config, or raise if the recorded one differs from it.

    An option added to the code after the stage was trained is not a change while it
    holds its default (defaults of new options keep the old behaviour).
    """
    current = json.loads(json.dumps(dataclasses.asdict(stage), default=str))
    path = stage_dir / 'stage_config.json'
    if path.exists():
        recorded = json.loads(path.read_text())
        defaults = _default_paths(stage)
        changed = [c for c in _differences(recorded, current)
                   if _recorded(recorded, c) or c not in defaults]
        if changed:
            raise StageConfigMismatch(
                f'{stage.name}: the config has changed since {stage_dir} was trained '
                f'({", ".join(changed)}); run with --restart {stage.name} to retrain it')
        return
    if any(stage_dir.glob('*.pt')):
        LOG.warning('%s: no recorded config beside its checkpoints; taking the current one',
                    stage.name)
    stage_dir.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(current, indent=2))


def plot_curves(run_dir: pathlib.Path, names: list[str]) -> None:
    """Reward curves per stage, like the paper's Fig. 5 and 6 (mean return per update)."""
    import csv

    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    for name in names:
        path = run_dir / name / 'history.csv'
        if not path.exists():
            continue
        with path.open() as f:
            rows = list(csv.DictReader(f))
        it = np.array([float(r['iteration']) for r in rows])
        ret = np.array([float(r['mean_return'] or 'nan') for r in rows])
        fig, ax = plt.subplots(figsize=(7, 4))
        ax.plot(it, ret, lw=1.2)
        ax.set_xlabel('policy update')
        ax.set_ylabel('mean episode return')
        ax.set_title(f'{name}: mean reward')
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(run_dir / f'reward_{name}.png', dpi=110)
        plt.close(fig)


def _metadata(path: pathlib.Path) -> dict[str, str]:
    return {p.key: p.value for p in onnx.load(str(path)).metadata_props}


def export_stage(runner, stage: StageConfig, onnx_path: pathlib.Path, revision: str,
                 seed: int) -> None:
    """Write a stage's ONNX with the contract and what it was trained for."""
    export_actor(runner.alg.get_policy(), onnx_path, contract_for(stage.env),
                 {'stage': stage.name, 'iterations': runner.iteration,
                  'revision': revision, 'seed': seed}, limits=trained_for(stage.env))


def stage_dir_name(name: str, seed: int | str | None = None) -> str:
    """Where a stage trains: under its name, or ``<name>_seed<N>`` for a soup's further
    seed (``seed='*'``: the glob of them all)."""
    return name if seed is None else f'{name}_seed{seed}'


def reexport(config: TrainConfig, run_dir: pathlib.Path, revision: str,
             seed: int | None = None) -> pathlib.Path:
    """Export the last stage's final checkpoint (of the run's seed, or a soup's further
    ``seed``) again with the current contract code (a run trained before a contract key
    existed ships with it; the weights are the same)."""
    from training.runner import StageRunner

    index = len(config.stages) - 1
    stage = config.stages[index]
    run_seed = config.seed if seed is None else seed
    dir_name = stage_dir_name(stage.name, seed)
    runner = StageRunner(stage, run_dir, run_seed + index, dir_name)
    runner.load(run_dir / dir_name / 'final.pt')
    onnx_path = run_dir / dir_name / 'policy.onnx'
    trained_rev = json.loads(_metadata(onnx_path).get('training.revision',
                                                      json.dumps(revision)))
    export_stage(runner, stage, onnx_path, trained_rev, run_seed)
    error = max_export_error(runner.alg.get_policy(), onnx_path)
    if error > EXPORT_TOLERANCE:
        raise RuntimeError(f'{onnx_path}: torch and onnxruntime differ by {error:.2e}')
    LOG.info('re-exported %s (revision %s) with the current contract', onnx_path, trained_rev)
    return onnx_path


def run_stage(config: TrainConfig, index: int, run_dir: pathlib.Path,
              revision: str, seed: int | None = None) -> dict:
    """Train (or resume, or skip) stage ``index`` with the run's seed, or with a soup's
    further ``seed`` (from the same starting weights); export its ONNX; return its
    summary."""
    from training.runner import StageRunner

    stage = config.stages[index]
    run_seed = config.seed if seed is None else seed
    name = stage_dir_name(stage.name, seed)
    stage_dir = run_dir / name
    summary_path = stage_dir / 'summary.json'
    check_stage_config(stage, stage_dir)
    if (stage_dir / 'final.pt').exists() and (stage_dir / 'policy.onnx').exists():
        LOG.info('%s already trained (%s); skipping', name, stage_dir / 'final.pt')
        return json.loads(summary_path.read_text())
    runner = StageRunner(stage, run_dir, run_seed + index, name)
    checkpoints = runner.checkpoints()
    if checkpoints:
        LOG.info('%s: resuming from %s', name, checkpoints[-1])
        runner.load(checkpoints[-1])
    elif stage.init_from:
        init = run_dir / stage.init_from / 'final.pt'
        LOG.info('%s: initialised from %s', name, init)
        runner.load(init, weights_only=True)
    summary = runner.train()
    onnx_path = stage_dir / 'policy.onnx'
    export_stage(runner, stage, onnx_path, revision, run_seed)
    summary['export_max_abs_error'] = max_export_error(runner.alg.get_policy(), onnx_path)
    if summary['export_max_abs_error'] > EXPORT_TOLERANCE:
        raise RuntimeError(f'{onnx_path}: torch and onnxruntime differ by '
                           f"{summary['export_max_abs_error']:.2e} > {EXPORT_TOLERANCE}")
    summary_path.write_text(json.dumps(summary, indent=2, default=float))
    LOG.info('%s done in %.0f s: %.0f env steps/s = %.0f%% of the physics ceiling (%.0f)',
             name, summary['wall_s'], summary['collect_steps_per_s_mean'],
             100 * summary['fraction_of_ceiling'], summary['physics_ceiling_steps_per_s'])
    return summary


def sweep_headline(model: pathlib.Path) -> dict:
    """The command-tracking sweep of ``make eval`` (out/eval/), its headline figures."""
    from training.sweep import run_sweep, write
    from training.tracking import onnx_policy

    report = run_sweep(onnx_policy(model, contract_for(EnvConfig())))
    report['model'] = str(model)
    write(report, REPO / 'out' / 'eval', title=model.name)
    keep = ('points', 'points_within_mean', 'points_within_every_robot', 'yaw_drift_max',
            'mirror_worst', 'falls', 'stalls')
    return {'criteria': report['criteria'], **{
        name: {**{k: report[name][k] for k in keep},
               'ratio': {a: v['ratio'] for a, v in report[name]['per_axis'].items()}}
        for name in ('nominal', 'randomized', 'rough')}}


def final_network(config: TrainConfig, run_dir: pathlib.Path) -> pathlib.Path:
    """The last stage's network, or with ``soup_seeds`` the mean of its seeds' networks
    (``<run>/soup/policy.onnx``, averaged again on every call: it takes a second and the
    same files give the same bytes)."""
    from training.soup import soup_files

    name = config.stages[-1].name
    source = run_dir / name / 'policy.onnx'
    if not config.soup_seeds or not source.exists():
        return source
    parts = [source] + [run_dir / stage_dir_name(name, s) / 'policy.onnx'
                        for s in config.soup_seeds]
    missing = [str(p) for p in parts if not p.exists()]
    if missing:
        raise FileNotFoundError(f'the soup of {name} needs {", ".join(missing)}: train it with '
                                f'--stages {name}')
    return soup_files(parts, run_dir / 'soup' / 'policy.onnx')


def calibrate(config: TrainConfig, run_dir: pathlib.Path) -> pathlib.Path:
    """The final network (``final_network``) with its fitted command map
    (``training.calibrate``) in ``<run>/calibration/policy.onnx``, or the network itself
    when calibration is off.

    Resumable: a map fitted to the same network file (by hash) with the same settings and
    the same form of map (``training.calibrate.MAP_FORM``) is kept; any other change fits
    it again.
    """
    import hashlib

    from training.calibrate import MAP_FORM, calibrate_file

    stage = config.stages[-1]
    source = final_network(config, run_dir)
    if not config.calibration.enabled or not source.exists():
        return source
    out_dir = run_dir / 'calibration'
    target, record = out_dir / 'policy.onnx', out_dir / 'calibration.json'
    key = {'config': json.loads(json.dumps(dataclasses.asdict(config.calibration))),
           'map_form': MAP_FORM,
           'source_sha256': hashlib.sha256(source.read_bytes()).hexdigest()}
    if target.exists() and record.exists() and json.loads(record.read_text())['key'] == key:
        LOG.info('calibration: %s already fitted to %s; keeping it', target, source)
        return target
    fitted = calibrate_file(source, target, config.calibration, contract_for(stage.env))
    record.write_text(json.dumps({'key': key, 'revision': git_revision(), **fitted},
                                 indent=2) + '\n')
    return target


def install_curves(run_dir: pathlib.Path) -> list[pathlib.Path]:
    """The run's reward curves (``reward_<stage>.png``) beside the shipped policy, in place
    of the previous policy's."""
    for old in SHIP_DIR.glob('reward_*.png'):
        old.unlink()
    installed = []
    for curve in sorted(run_dir.glob('reward_*.png')):
        installed.append(SHIP_DIR / curve.name)
        shutil.copyfile(curve, installed[-1])
    return installed


def ship(config: TrainConfig, run_dir: pathlib.Path, summaries: dict, command: str,
         episodes: int, revision: str) -> pathlib.Path:
    """Evaluate the final policy (the last stage's, calibrated) and install it with its
    sidecar."""
    from training.evaluate import evaluate

    name = config.stages[-1].name
    reexported = False
    for seed in (None, *config.soup_seeds):
        stage_file = run_dir / stage_dir_name(name, seed) / 'policy.onnx'
        if TrainedFor.from_metadata(_metadata(stage_file)) is None:
            reexport(config, run_dir, revision, seed)
            reexported = True
    final = calibrate(config, run_dir)
    calibrated = final.parent == run_dir / 'calibration'
    evaluation = {t: {k: v for k, v in evaluate(final, t, episodes).items()
                      if k != 'per_episode'} for t in ('flat', 'rough')}
    evaluation['sweep'] = sweep_headline(final)
    SHIP_DIR.mkdir(parents=True, exist_ok=True)
    target = SHIP_DIR / 'policy.onnx'
    shutil.copyfile(final, target)
    install_curves(run_dir)
    sidecar = {
        'command': command, 'seed': config.seed, 'soup_seeds': list(config.soup_seeds),
        'revision': revision,
        'trained_at': time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime()),
        'training_wall_s': {k: v.get('wall_s') for k, v in summaries.items()},
        'stages': summaries, 'evaluation': evaluation, 'reexported': reexported,
        'calibration': (json.loads((final.parent / 'calibration.json').read_text())
                        if calibrated else None),
        'config': dataclasses.asdict(config),
    }
    (SHIP_DIR / 'policy.json').write_text(json.dumps(sidecar, indent=2, default=str) + '\n')
    LOG.info('shipped %s (flat fall rate %.2f, lin-vel RMSE %.3f m/s, yaw RMSE %.3f rad/s; '
             'rough fall rate %.2f)', target, evaluation['flat']['fall_rate'],
             evaluation['flat']['lin_vel_rmse'], evaluation['flat']['yaw_rate_rmse'],
             evaluation['rough']['fall_rate'])
    return target


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m training.train', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--smoke', action='store_true', help='tiny budget of both stages')
    parser.add_argument('--run-dir', type=pathlib.Path, default=None)
    parser.add_argument('--stages', nargs='+', default=None, help='run only these stages')
    parser.add_argument('--seed', type=int, default=None)
    parser.add_argument('--fresh', action='store_true', help='delete the run directory first')
    parser.add_argument('--restart', metavar='STAGE', default=None,
                        help='discard this stage and the stages after it, keep the earlier')
    parser.add_argument('--ship', action='store_true',
                        help='evaluate and install the final policy into hexapod_policy')
    parser.add_argument('--eval-episodes', type=int, default=20)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format='%(asctime)s %(name)s: %(message)s',
                        datefmt='%H:%M:%S')
    revision = git_revision()  # the code that trains, before the run writes anything
    config = default_config(smoke=args.smoke)
    if args.seed is not None:
        config = dataclasses.replace(config, seed=args.seed)
    run_dir = args.run_dir or REPO / config.run_dir
    if args.fresh and run_dir.exists():
        shutil.rmtree(run_dir)
    names = [s.name for s in config.stages]
    if args.restart is not None:
        if args.restart not in names:
            parser.error(f'--restart: no stage {args.restart!r} (stages: {", ".join(names)})')
        discard = [run_dir / n for n in names[names.index(args.restart):]]
        discard += sorted(run_dir.glob(stage_dir_name(names[-1], '*')))
        discard.append(run_dir / 'soup')
        for path in discard:
            if path.exists():
                LOG.info('--restart: discarding %s', path)
                shutil.rmtree(path)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / 'config.json').write_text(json.dumps(dataclasses.asdict(config), indent=2,
                                                    default=str))
    wanted = args.stages or names
    summaries = {}
    for index, name in enumerate(names):
        if name in wanted:
            summaries[name] = run_stage(config, index, run_dir, revision)
    extra = [stage_dir_name(names[-1], s) for s in config.soup_seeds]
    if names[-1] in wanted:
        for seed, name in zip(config.soup_seeds, extra):
            summaries[name] = run_stage(config, len(names) - 1, run_dir, revision, seed)
    plot_curves(run_dir, names + extra)
    calibrate(config, run_dir)
    if args.ship:
        command = 'python -m training.train ' + ' '.join(argv or sys.argv[1:])
        ship(config, run_dir, summaries, command, args.eval_episodes, revision)
    return 0


if __name__ == '__main__':
    sys.exit(main())
