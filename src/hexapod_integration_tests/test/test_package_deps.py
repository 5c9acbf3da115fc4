"""Every package.xml declares what its package's code imports, and nothing stale.

For each package in src/, the absolute imports of every .py file under
``src/<pkg>/<pkg>/`` (runtime code) and ``src/<pkg>/test/`` (its tests) are collected
with ``ast`` (top-level module names, wherever the import statement sits; the standard
library, the package itself, the test directory's own helper modules and the plain Python
packages at the repository root such as ``training`` are left out)
and mapped to package.xml keys with :data:`IMPORT_KEYS`. Runtime imports must be
``depend``/``exec_depend``, test-only imports may also be ``test_depend``, and every
declared key must be imported by the code that needs it (runtime code for
``depend``/``exec_depend``, tests for ``test_depend``) unless :data:`NOT_IMPORTED` says
why it is declared anyway.
"""

from __future__ import annotations

import ast
import pathlib
import sys
import xml.etree.ElementTree as ET

import pytest

# The workspace root: the first folder above this file with packages in src/.
ROOT = next(parent for parent in pathlib.Path(__file__).resolve().parents
            if any(parent.glob('src/*/package.xml')))
SRC = ROOT / 'src'
PACKAGES = sorted(p.parent.name for p in SRC.glob('*/package.xml'))

# Import name -> package.xml key. ROS packages (rclpy, message packages, ...) are their
# own keys; Python libraries use their rosdep keys. The PyPI-only libraries keep the bare
# keys this workspace's package.xml files have always used (requirements.txt installs
# them). Sibling hexapod_* packages map to themselves (see key_of).
IMPORT_KEYS = {
    # ROS 2 packages
    'ament_index_python': 'ament_index_python',
    'builtin_interfaces': 'builtin_interfaces',
    'diagnostic_msgs': 'diagnostic_msgs',
    'geometry_msgs': 'geometry_msgs',
    'launch': 'launch',
    'launch_ros': 'launch_ros',
    'lifecycle_msgs': 'lifecycle_msgs',
    'nav_msgs': 'nav_msgs',
    'rcl_interfaces': 'rcl_interfaces',
    'rclpy': 'rclpy',
    'rosgraph_msgs': 'rosgraph_msgs',
    'sensor_msgs': 'sensor_msgs',
    'std_msgs': 'std_msgs',
    'std_srvs': 'std_srvs',
    'dynamixel_sdk': 'dynamixel_sdk',  # ROBOTIS' ROS package (PyPI: dynamixel-sdk)
    # Python libraries with rosdep keys
    'PIL': 'python3-pil',
    'hypothesis': 'python3-hypothesis',
    'matplotlib': 'python3-matplotlib',
    'numpy': 'python3-numpy',
    'pytest': 'python3-pytest',
    'serial': 'python3-serial',
    'yaml': 'python3-yaml',
    # PyPI only
    'mcap': 'mcap',
    'mcap_ros2': 'mcap-ros2-support',
    'mujoco': 'mujoco',
    'onnx': 'onnx',
    'onnxruntime': 'onnxruntime',
    'rosbags': 'rosbags',
}

# Keys declared on purpose although no code of the package imports them: pkg -> key -> why.
NOT_IMPORTED = {
    'hexapod_bringup': {
        'hexapod_driver': 'the robot graphs (config/robot*.yaml) start its driver_node',
        'hexapod_imu': 'the robot graphs (config/robot*.yaml) start its imu_node',
        'hexapod_hil': 'the hil graph (config/hil.yaml) starts its hil_sim',
    },
    'hexapod_driver': {
        'lifecycle_msgs': 'driver_node is an rclpy.lifecycle node: its lifecycle '
                          'services and transition events are lifecycle_msgs types',
    },
}

RUNTIME_TAGS = ('depend', 'exec_depend')
TEST_TAGS = ('test_depend',)


def key_of(name: str) -> str | None:
    if name in PACKAGES:
        return name
    return IMPORT_KEYS.get(name)


def python_files(directory: pathlib.Path) -> list[pathlib.Path]:
    return sorted(p for p in directory.rglob('*.py') if '__pycache__' not in p.parts)


def local_modules(directory: pathlib.Path) -> set[str]:
    """Modules a file in ``directory`` can import by bare name (test helpers, conftest)."""
    if not directory.is_dir():
        return set()
    return ({p.stem for p in directory.glob('*.py')}
            | {p.name for p in directory.iterdir() if (p / '__init__.py').is_file()})


def imported_names(files: list[pathlib.Path]) -> dict[str, set[str]]:
    """Top-level names of the absolute imports in ``files`` -> files that import them."""
    names: dict[str, set[str]] = {}
    for path in files:
        tree = ast.parse(path.read_text(encoding='utf-8'), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                modules = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                modules = [node.module]
            else:
                continue
            for module in modules:
                names.setdefault(module.split('.')[0], set()).add(
                    str(path.relative_to(ROOT)))
    return names


def repository_packages() -> set[str]:
    """Plain Python packages at the repository root (training, ...): no package.xml key."""
    return {p.parent.name for p in ROOT.glob('*/__init__.py')}


def third_party(pkg: str, directory: pathlib.Path) -> dict[str, set[str]]:
    ignored = (set(sys.stdlib_module_names) | {pkg} | local_modules(directory)
               | repository_packages())
    return {name: files for name, files in imported_names(python_files(directory)).items()
            if name not in ignored}


def declared(pkg: str) -> dict[str, list[str]]:
    """package.xml key -> the tags that declare it."""
    root = ET.parse(SRC / pkg / 'package.xml').getroot()
    assert root.tag == 'package' and root.get('format') == '3', f'{pkg}: not format 3'
    assert root.findtext('name') == pkg, f'{pkg}: <name> is {root.findtext("name")!r}'
    keys: dict[str, list[str]] = {}
    for tag in RUNTIME_TAGS + TEST_TAGS:
        for element in root.findall(tag):
            keys.setdefault((element.text or '').strip(), []).append(tag)
    return keys


@pytest.mark.parametrize('pkg', PACKAGES)
def test_package_xml_declares_what_the_code_imports(pkg):
    runtime = third_party(pkg, SRC / pkg / pkg)
    tests = third_party(pkg, SRC / pkg / 'test')
    keys = declared(pkg)
    problems = []

    unknown = sorted(name for name in set(runtime) | set(tests) if key_of(name) is None)
    for name in unknown:
        where = sorted(runtime.get(name, set()) | tests.get(name, set()))
        problems.append(f'import {name!r} ({", ".join(where)}) has no package.xml key: add it '
                        f'to IMPORT_KEYS in {pathlib.Path(__file__).relative_to(ROOT)}')

    runtime_keys = {key_of(name): name for name in runtime if key_of(name)}
    test_keys = {key_of(name): name for name in tests if key_of(name)}
    for key, name in sorted(runtime_keys.items()):
        if not set(keys.get(key, ())) & set(RUNTIME_TAGS):
            problems.append(f'<exec_depend>{key}</exec_depend> missing: {pkg} imports '
                            f'{name} in {", ".join(sorted(runtime[name]))}')
    for key, name in sorted(test_keys.items()):
        if key not in keys and key not in runtime_keys:
            problems.append(f'<test_depend>{key}</test_depend> missing: the tests import '
                            f'{name} in {", ".join(sorted(tests[name]))}')

    reasons = NOT_IMPORTED.get(pkg, {})
    for key, tags in sorted(keys.items()):
        if len(tags) > 1:
            problems.append(f'{key} is declared more than once: {tags}')
        if key in reasons:
            continue
        if set(tags) & set(RUNTIME_TAGS) and key not in runtime_keys:
            problems.append(f'stale <{tags[0]}>{key}</{tags[0]}>: {pkg}/{pkg} never imports '
                            'it (a test-only import is a test_depend; or say why in '
                            'NOT_IMPORTED)')
        elif set(tags) <= set(TEST_TAGS) and key not in test_keys:
            problems.append(f'stale <test_depend>{key}</test_depend>: {pkg}/test never '
                            'imports it')
    for key in sorted(set(reasons) - set(keys)):
        problems.append(f'NOT_IMPORTED names {key}, which package.xml does not declare')

    assert not problems, f'src/{pkg}/package.xml:\n  ' + '\n  '.join(problems)


def test_every_package_is_checked():
    assert len(PACKAGES) >= 7, PACKAGES
    for pkg in PACKAGES:
        assert (SRC / pkg / pkg / '__init__.py').is_file(), pkg
