"""The shared parameter table: validation, descriptors, help and README sections."""

from __future__ import annotations

import math

import pytest

from hexapod_description.params import (Param, ParameterError, ParamTable, covariance3x3,
                                        diagonal3x3)

TABLE = ParamTable(
    node='demo_node', package='demo_pkg', executable='demo', summary='A node for tests.',
    params=(
        Param('rate_hz', 50.0, 'loop rate (Hz)', low=0.0, high=1000.0, open_low=True),
        Param('count', 3, 'how many', low=1),
        Param('mode', 'fast', 'speed', choices=('fast', 'slow')),
        Param('enabled', True, 'on or off', read_only=False),
        Param('gains', [1.0, 2.0, 3.0], 'three gains', low=0.0, length=3),
        Param('cov', diagonal3x3(1.0, 2.0, 3.0), 'a covariance', check=covariance3x3,
              rule='symmetric'),
        Param('label', 'x', 'a name'),
    ))


def test_defaults_validate_and_an_int_is_accepted_for_a_float():
    assert TABLE.validate({}) == TABLE.defaults()
    values = TABLE.validate({'rate_hz': 50, 'gains': (1, 2, 3)})
    assert values['rate_hz'] == 50.0 and isinstance(values['rate_hz'], float)
    assert values['gains'] == [1.0, 2.0, 3.0]


@pytest.mark.parametrize('name, value, message', [
    ('rate_hz', 0.0, 'rate_hz must be in (0, 1000], got 0.0'),
    ('rate_hz', 1000.5, 'rate_hz must be in (0, 1000], got 1000.5'),
    ('rate_hz', math.nan, 'rate_hz must be a finite number, got nan'),
    ('rate_hz', True, 'rate_hz must be a finite number, got True'),
    ('count', 0, 'count must be >= 1, got 0'),
    ('count', 2.0, 'count must be an integer, got 2.0'),
    ('mode', 'medium', "mode must be one of ['fast', 'slow'], got 'medium'"),
    ('enabled', 1, 'enabled must be true or false, got 1'),
    ('gains', [1.0, 2.0], 'gains must have 3 elements, got 2'),
    ('gains', [1.0, -2.0, 3.0], 'gains [1] must be >= 0, got -2.0'),
    ('gains', 1.0, 'gains must be a non-empty list'),
    ('cov', [1.0, 2.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], 'cov is not symmetric'),
    ('label', 3, 'label must be a string, got 3'),
])
def test_each_bad_value_is_named_with_what_is_valid(name, value, message):
    with pytest.raises(ParameterError) as info:
        TABLE.validate({name: value})
    assert message in str(info.value)


def test_every_problem_is_reported_at_once_and_unknown_names_refused():
    with pytest.raises(ParameterError) as info:
        TABLE.validate({'count': 0, 'mode': 'x', 'colour': 'red'})
    text = str(info.value)
    assert "unknown parameter 'colour'" in text and 'count' in text and 'mode' in text
    with pytest.raises(ParameterError, match='unknown parameters'):
        TABLE.defaults(colour='red')


def test_a_bad_default_or_a_duplicate_name_is_a_programming_error():
    with pytest.raises(ValueError, match='invalid default'):
        Param('mode', 'medium', 'x', choices=('fast', 'slow'))
    with pytest.raises(ValueError, match='empty'):
        Param('gains', [], 'x')
    with pytest.raises(ValueError, match='duplicate'):
        ParamTable('n', 'p', 'e', 's', (Param('a', 1, 'x'), Param('a', 2, 'y')))


def test_descriptor_carries_type_range_and_constraints():
    rate = TABLE['rate_hz'].descriptor()
    assert rate.description == 'loop rate (Hz)' and rate.read_only
    assert rate.floating_point_range[0].from_value == 0.0
    assert rate.floating_point_range[0].to_value == 1000.0
    assert rate.additional_constraints == 'double; in (0, 1000]'
    count = TABLE['count'].descriptor()
    assert count.integer_range[0].from_value == 1 and count.integer_range[0].step == 1
    assert TABLE['mode'].descriptor().additional_constraints == 'string; one of fast, slow'
    assert not TABLE['enabled'].descriptor().read_only
    assert TABLE['gains'].descriptor().additional_constraints == 'double[]; each >= 0; 3 elements'


def test_help_and_markdown_list_every_parameter():
    text = TABLE.help_text()
    assert text.startswith('usage: ros2 run demo_pkg demo ')
    assert '  rate_hz (double, default 50.0; in (0, 1000])' in text
    assert 'enabled (bool, default true) [settable at run time]' in text
    assert 'exit status: 0' in text
    table = TABLE.markdown()
    for p in TABLE.params:
        assert f'| `{p.name}` | {p.type_name} |' in table


def test_readme_section_is_found_replaced_or_appended():
    readme = '# demo\n\nintro\n'
    updated = TABLE.update_readme(readme)
    assert TABLE.readme_section(updated) == TABLE.markdown()
    stale = updated.replace('loop rate (Hz)', 'old text')
    assert TABLE.readme_section(stale) != TABLE.markdown()
    assert TABLE.update_readme(stale) == updated
    assert TABLE.readme_section(readme) is None
