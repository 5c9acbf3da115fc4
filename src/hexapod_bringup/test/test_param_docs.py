"""Each package README's parameter table is the node's own table, rendered."""

from __future__ import annotations

import pathlib

import pytest

from hexapod_bringup import param_docs

ROOT = pathlib.Path(__file__).resolve().parents[3]


@pytest.mark.parametrize('target', list(param_docs.TABLES))
def test_readme_parameter_section_is_current(target):
    table = param_docs.load_table(target)
    readme = ROOT / param_docs.TABLES[target]
    section = table.readme_section(readme.read_text(encoding='utf-8'))
    assert section is not None, f'{readme} has no generated parameter section'
    assert section == table.markdown(), (
        f'{readme} is stale: python -m hexapod_bringup.param_docs --write')


def test_every_parameter_has_a_description_and_numbers_a_range():
    """A user reading ros2 param describe learns what is valid for every number."""
    unbounded = []
    for target in param_docs.TABLES:
        table = param_docs.load_table(target)
        for p in table.params:
            assert p.description, f'{table.node}.{p.name} has no description'
            if p.element_type in (int, float) and p.low is None and p.high is None \
                    and p.choices is None \
                    and p.check is None:
                unbounded.append(f'{table.node}.{p.name}')
    # Offsets and start poses may take any finite value; everything else has a range.
    allowed = {'rtmg_node.stance_width_offset', 'rtmg_node.stance_height_offset',
               'sim_bridge.physics.start_x', 'sim_bridge.physics.start_y',
               'sim_bridge.physics.start_yaw', 'sim_bridge.physics.base_mass_delta',
               'hil_sim.physics.start_x', 'hil_sim.physics.start_y',
               'hil_sim.physics.start_yaw', 'hil_sim.physics.base_mass_delta'}
    assert set(unbounded) <= allowed, sorted(set(unbounded) - allowed)


def test_check_mode_reports_and_write_mode_fixes(tmp_path):
    for readme in param_docs.TABLES.values():
        target = tmp_path / readme
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text('# a package\n', encoding='utf-8')
    assert param_docs.main(['--root', str(tmp_path)]) == 1
    assert param_docs.main(['--root', str(tmp_path), '--write']) == 0
    assert param_docs.main(['--root', str(tmp_path)]) == 0
