"""Keep each package README's parameter table in step with its node's table.

``python -m hexapod_bringup.param_docs`` checks (exit 1 and a list of stale READMEs);
``--write`` rewrites the generated sections. The tables are the nodes' own
(:class:`hexapod_description.params.ParamTable`), so ``--help``, ``ros2 param describe``
and the README say the same thing.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import pathlib
import sys
from typing import Sequence

LOG = logging.getLogger('hexapod_bringup.param_docs')

#: ``module:attribute`` of each node's table -> its README, relative to the repository.
TABLES: dict[str, str] = {
    'hexapod_bringup.record:PARAMETERS': 'src/hexapod_bringup/README.md',
    'hexapod_driver.driver_node:PARAMETERS': 'src/hexapod_driver/README.md',
    'hexapod_hil.hil_node:PARAMETERS': 'src/hexapod_hil/README.md',
    'hexapod_imu.imu_node:PARAMETERS': 'src/hexapod_imu/README.md',
    'hexapod_policy.config:PARAMETERS': 'src/hexapod_policy/README.md',
    'hexapod_rtmg.rtmg_node:PARAMETERS': 'src/hexapod_rtmg/README.md',
    'hexapod_sim_bridge.sim_bridge_node:PARAMETERS': 'src/hexapod_sim_bridge/README.md',
}


def load_table(target: str):
    """The ParamTable named ``module:attribute``."""
    module, _, attribute = target.partition(':')
    return getattr(importlib.import_module(module), attribute)


def stale_readmes(root: pathlib.Path, write: bool = False) -> list[str]:
    """READMEs whose generated section differs from the table (rewritten with ``write``)."""
    stale = []
    for target, readme in TABLES.items():
        table, path = load_table(target), root / readme
        text = path.read_text(encoding='utf-8')
        if table.readme_section(text) == table.markdown():
            continue
        stale.append(readme)
        if write:
            path.write_text(table.update_readme(text), encoding='utf-8')
            LOG.info('rewrote the parameters of %s in %s', table.node, readme)
    return stale


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--root', type=pathlib.Path, default=pathlib.Path.cwd(),
                        help='repository root (default: the current directory)')
    parser.add_argument('--write', action='store_true', help='rewrite stale sections')
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format='%(message)s')
    stale = stale_readmes(args.root, write=args.write)
    if stale and not args.write:
        LOG.error('parameter tables out of date in %s; run python -m '
                  'hexapod_bringup.param_docs --write', ', '.join(stale))
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
