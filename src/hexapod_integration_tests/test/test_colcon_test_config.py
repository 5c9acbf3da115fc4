"""``colcon test`` runs what ``make test`` runs: pytest, over every package, alike.

colcon's Python test step uses pytest only for a package whose setup.py declares pytest as
a test dependency (``extras_require={'test': [...]}``), else unittest, which finds none of
our tests; its pytest arguments come from colcon.meta, per package name, and must be the
``addopts`` that pytest.ini gives ``make test``. ``.ci/run`` compares the two runners'
counts. Pure file reading.
"""

from __future__ import annotations

import ast
import configparser
import json
import pathlib
import shlex
import xml.etree.ElementTree as ET

import pytest

from workspace_root import REPO_ROOT


def _packages() -> dict[str, pathlib.Path]:
    """Package name -> folder, for every ament_python package under src/."""
    found = {}
    for xml in sorted(REPO_ROOT.glob('src/*/package.xml')):
        root = ET.parse(xml).getroot()
        if root.findtext('export/build_type') == 'ament_python':
            found[root.findtext('name')] = xml.parent
    return found


PACKAGES = _packages()


def _test_extra(setup_py: pathlib.Path) -> list[str]:
    """The literal ``extras_require['test']`` of the ``setup()`` call in ``setup_py``."""
    for node in ast.walk(ast.parse(setup_py.read_text(), str(setup_py))):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'setup':
            for kw in node.keywords:
                if kw.arg == 'extras_require':
                    return list(ast.literal_eval(kw.value).get('test', []))
    return []


def test_the_workspace_has_its_packages() -> None:
    assert {'hexapod_policy', 'hexapod_integration_tests'} <= set(PACKAGES)


@pytest.mark.parametrize('package', sorted(PACKAGES))
def test_setup_py_declares_pytest_for_colcon(package: str) -> None:
    extra = _test_extra(PACKAGES[package] / 'setup.py')
    assert 'pytest' in extra, (
        f"{package}/setup.py: extras_require={{'test': ['pytest', ...]}} is missing, so "
        f'colcon test would run unittest and find no test')
    assert 'pytest-timeout' in extra, f'{package}: colcon.meta passes --timeout'


def test_colcon_meta_gives_every_package_the_make_test_arguments() -> None:
    ini = configparser.ConfigParser()
    ini.read(REPO_ROOT / 'pytest.ini')
    addopts = shlex.split(ini['pytest']['addopts'])
    names = json.loads((REPO_ROOT / 'colcon.meta').read_text())['names']
    assert set(names) == set(PACKAGES), 'colcon.meta must name every package, and only those'
    for package, options in names.items():
        assert options.get('pytest-args') == addopts, (
            f'colcon.meta {package}: pytest-args {options.get("pytest-args")}, '
            f'pytest.ini addopts {addopts}')
