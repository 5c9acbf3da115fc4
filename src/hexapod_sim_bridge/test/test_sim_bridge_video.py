"""Optional off-screen video: a GIF of a short run where rendering works, else a clear error.

A test that constructs a ``mujoco.Renderer`` asks for the workspace conftest's
``offscreen_rendering`` fixture first: it skips where a child-process probe could not
render, since a second failed Renderer in one process aborts it
(test_sim_bridge_video_no_gl.py).
"""

import numpy as np
import pytest

from hexapod_description import model as hexmodel
from hexapod_description.ros_spin import StartupError
from hexapod_sim_bridge import video as video_module
from hexapod_sim_bridge.sim_core import SimConfig, SimCore
from hexapod_sim_bridge.video import VideoRecorder, VideoUnavailableError


@pytest.fixture(scope='module')
def flat_model():
    return hexmodel.load_model('flat')


def test_gif_of_a_short_run(offscreen_rendering, tmp_path, flat_model):
    core = SimCore(SimConfig(), model=flat_model)
    path = tmp_path / 'run.gif'
    try:
        recorder = core.start_video(path, width=96, height=72, fps=25.0)
    except VideoUnavailableError as err:
        pytest.skip(f'no off-screen rendering here: {err}')
    assert recorder.every == 2  # 25 fps at 50 Hz control
    for _ in range(10):
        core.step_control_period()
    assert core.stop_video() == path
    assert core.video is None
    from PIL import Image
    with Image.open(path) as gif:
        assert gif.size == (96, 72)
        assert gif.n_frames == 5
        frame = np.asarray(gif.convert('RGB'))
    assert frame.std() > 1.0  # a rendered scene, not a blank frame


def test_missing_renderer_gives_advice_not_a_traceback(tmp_path, flat_model, monkeypatch):
    def broken(*args, **kwargs):
        raise AttributeError("'NoneType' object has no attribute 'glGetError'")

    monkeypatch.setattr(video_module.mujoco, 'Renderer', broken)
    with pytest.raises(VideoUnavailableError, match='libosmesa6'):
        VideoRecorder(flat_model, tmp_path / 'x.gif', control_period=0.02)


@pytest.mark.parametrize('kw, match', [
    (dict(path='x.avi'), r'\.gif or \.mp4'),
    (dict(path='x.gif', fps=0.0), 'fps'),
    (dict(path='x.gif', width=100000), 'off-screen buffer'),
    (dict(path='x.gif', height=0), 'at least 1x1'),
])
def test_bad_video_options_are_refused(tmp_path, flat_model, kw, match):
    path = tmp_path / kw.pop('path')
    with pytest.raises(ValueError, match=match):
        VideoRecorder(flat_model, path, control_period=0.02, **kw)


def test_node_writes_its_video_when_destroyed(offscreen_rendering, ros, tmp_path):
    path = tmp_path / 'node.gif'
    try:
        bridge = ros.bridge(mode='lockstep', lockstep_timeout=0.01, video_path=str(path),
                            video_width=64, video_height=48, video_fps=50.0)
    except StartupError as err:  # the node's refusal wraps VideoUnavailableError
        assert isinstance(err.__cause__, VideoUnavailableError)
        pytest.skip(f'no off-screen rendering here: {err}')
    # Software GL renders a frame per step: seconds each on a loaded 2-core machine, so a
    # deadline that only catches a hang.
    ros.spin_until(lambda: bridge.core.steps >= 6, deadline_s=300.0)
    ros.nodes.remove(bridge)
    ros.executor.remove_node(bridge)
    bridge.destroy_node()
    from PIL import Image
    with Image.open(path) as gif:
        assert gif.n_frames >= 6


def test_node_without_a_renderer_refuses_to_start(ros, tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise AttributeError("'NoneType' object has no attribute 'glGetError'")

    monkeypatch.setattr(video_module.mujoco, 'Renderer', broken)
    with pytest.raises(StartupError, match='libosmesa6'):
        ros.bridge(video_path=str(tmp_path / 'x.gif'))
