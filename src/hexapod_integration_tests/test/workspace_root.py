"""Where the repository is, found from this file: the tests here read files of the whole
repository (docs, the colcon install, the shipped model) and import its ``training``
package, which is a plain Python package at the root, not a ROS package.

Under ``make test`` and ``colcon test`` alike this file is
``<repository>/src/hexapod_integration_tests/test/workspace_root.py``; the root is the
nearest folder above it that holds ``training/__init__.py`` and ``src/``.
"""

from __future__ import annotations

import pathlib


def find_repository_root(start: pathlib.Path) -> pathlib.Path | None:
    """The nearest folder above ``start`` with the ``training`` package and ``src/``."""
    for folder in pathlib.Path(start).resolve().parents:
        if (folder / 'training' / '__init__.py').is_file() and (folder / 'src').is_dir():
            return folder
    return None


#: The repository root (None where this package was copied out of the repository).
REPO_ROOT = find_repository_root(pathlib.Path(__file__))
