"""Set-up of the cross-package tests: the repository's ``training`` package importable.

``colcon test`` runs these tests from this package's folder with only the ROS packages'
install on ``sys.path``; ``training/`` is not a ROS package, so the repository root, found
by walking up from this file (:mod:`workspace_root`), is put first on ``sys.path`` here,
before any test module imports ``training``. The tests that need training's torch side
skip without torch (``pytest.importorskip('torch')``).
"""

import sys

from workspace_root import REPO_ROOT

if REPO_ROOT is not None and str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))
