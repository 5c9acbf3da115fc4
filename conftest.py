"""Workspace-wide pytest set-up: keep ROS traffic on this machine, in a domain of our own.

MuJoCo picks its OpenGL backend when it is first imported, so off-screen rendering
(osmesa) is chosen here, before any test imports mujoco, where Debian's libOSMesa is
installed; nothing but the video tests needs a GL backend.

Whether rendering works is found out once per session, in a child process
(:func:`rendering_unavailable`), never by constructing a ``mujoco.Renderer`` in the test
process: where no back-end is usable the first attempt raises and the second one in the
same process aborts it (``__cxa_guard_acquire detected recursive initialization``). A
test that renders asks for the ``offscreen_rendering`` fixture and skips with the probe's
reason when it failed.
"""

import ctypes.util
import functools
import os
import signal
import subprocess
import sys

import pytest

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(40 + os.getpid() % 50))
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
if 'MUJOCO_GL' not in os.environ and ctypes.util.find_library('OSMesa'):
    os.environ['MUJOCO_GL'] = 'osmesa'
    os.environ.setdefault('PYOPENGL_PLATFORM', 'osmesa')

# One frame of a tiny scene, rendered the way hexapod_sim_bridge.video does it.
_PROBE = """
import mujoco
model = mujoco.MjModel.from_xml_string(
    '<mujoco><visual><global offwidth="16" offheight="16"/></visual><worldbody>'
    '<light pos="0 0 1"/><geom type="sphere" size="0.1"/></worldbody></mujoco>')
data = mujoco.MjData(model)
mujoco.mj_forward(model, data)
renderer = mujoco.Renderer(model, height=8, width=8)
renderer.update_scene(data)
frame = renderer.render()
renderer.close()
assert frame.shape == (8, 8, 3), frame.shape
print('rendered', frame.shape)
"""

PROBE_TIMEOUT_S = 120.0


def probe_rendering(env=None, timeout_s=PROBE_TIMEOUT_S):
    """Render one frame in a child process with ``env``; None if it worked, else why not."""
    env = dict(os.environ if env is None else env)
    backend = (f"MUJOCO_GL={env['MUJOCO_GL']!r}" if 'MUJOCO_GL' in env
               else "MUJOCO_GL unset: mujoco's default, glfw")
    try:
        proc = subprocess.run([sys.executable, '-c', _PROBE], env=env, capture_output=True,
                              text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        detail = f'the probe rendered nothing in {timeout_s:g} s'
    else:
        if proc.returncode == 0:
            return None
        lines = [line for line in (proc.stderr + proc.stdout).splitlines() if line.strip()]
        if proc.returncode < 0:
            detail = f'the probe was killed by {signal.Signals(-proc.returncode).name}'
        else:
            detail = f'the probe exited with status {proc.returncode}'
        if lines:
            detail += f': {lines[-1].strip()}'
    return (f'no off-screen rendering here ({backend}; {detail}); install OSMesa '
            '(sudo apt-get install libosmesa6) or set MUJOCO_GL=egl')


@functools.lru_cache(maxsize=None)
def rendering_unavailable():
    """The probe with this process's environment, run once per session."""
    return probe_rendering()


@pytest.fixture(scope='session')
def offscreen_rendering():
    """Skip the test, with the probe's reason, where mujoco cannot render off-screen."""
    reason = rendering_unavailable()
    if reason is not None:
        pytest.skip(reason)


@pytest.fixture(scope='session')
def rendering_probe():
    """:func:`probe_rendering`, for a test that needs to probe another environment."""
    return probe_rendering
