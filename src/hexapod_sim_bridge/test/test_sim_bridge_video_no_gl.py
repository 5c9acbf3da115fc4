"""Without a usable OpenGL back-end the video tests skip and their process survives.

Where no back-end works (no libOSMesa, mujoco's default glfw and no display), the first
``mujoco.Renderer`` of a process raises and the second one aborts the whole process
(``libc++abi: __cxa_guard_acquire detected recursive initialization``), which used to
kill pytest. The video tests now skip on the workspace conftest's probe, which renders in
a child process, and never construct a Renderer in the test process when it failed. This
test runs the video test file in a child pytest under such an environment.
"""

import os
import pathlib
import re
import subprocess
import sys

import pytest

VIDEO_TESTS = pathlib.Path(__file__).with_name('test_sim_bridge_video.py')
RENDERING_TESTS = ('test_gif_of_a_short_run', 'test_node_writes_its_video_when_destroyed')


def no_gl_environment() -> dict:
    """glfw without a display: unusable on any machine, and the case that aborted."""
    env = dict(os.environ)
    for name in ('DISPLAY', 'WAYLAND_DISPLAY', 'PYOPENGL_PLATFORM'):
        env.pop(name, None)
    env['MUJOCO_GL'] = 'glfw'
    return env


def test_video_tests_skip_and_survive_without_a_gl_backend(rendering_probe, request):
    env = no_gl_environment()
    reason = rendering_probe(env)
    if reason is None:
        pytest.skip('glfw renders without a display on this machine: nothing to prove')
    assert "MUJOCO_GL='glfw'" in reason
    proc = subprocess.run(
        [sys.executable, '-m', 'pytest', '-v', '-p', 'no:cacheprovider', str(VIDEO_TESTS)],
        cwd=request.config.rootpath, env=env, capture_output=True, text=True, timeout=540)
    out = proc.stdout + proc.stderr
    assert 'Fatal Python error' not in out, out[-6000:]
    assert proc.returncode == 0, out[-6000:]
    for name in RENDERING_TESTS:
        assert re.search(rf'::{name} SKIPPED', out), f'{name} not skipped:\n{out[-6000:]}'
    reasons = re.findall(r'^SKIPPED \[\d+\] .*?: (.*)$', out, flags=re.MULTILINE)
    assert len(reasons) == len(RENDERING_TESTS), out[-6000:]
    assert all(r.startswith("no off-screen rendering here (MUJOCO_GL='glfw'") for r in reasons)
    assert re.search(r'\b2 skipped\b', out), out[-6000:]
