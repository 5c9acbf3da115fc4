"""Optional off-screen video of a run: mujoco.Renderer frames written as GIF or MP4.

Rendering needs an off-screen OpenGL back-end chosen by ``MUJOCO_GL`` before mujoco is
first imported (``hexapod_sim_bridge/__init__.py`` picks ``osmesa`` when the variable is
unset and libOSMesa is installed; ``egl`` also works where a GPU or Mesa's EGL is
present). On Debian OSMesa is the package ``libosmesa6``. When no back-end works,
:class:`VideoRecorder` raises :class:`VideoUnavailableError` with that advice instead
of a bare OpenGL traceback.

``.gif`` is written with Pillow (frames are kept palettised in memory, so keep videos
short and small); ``.mp4`` is streamed to an ``ffmpeg`` found on PATH.
"""

from __future__ import annotations

import logging
import os
import pathlib
import shutil
import subprocess

import mujoco
import numpy as np

LOG = logging.getLogger(__name__)


class VideoUnavailableError(RuntimeError):
    """Off-screen rendering or the video writer is not available on this machine."""


def _unavailable(what: str, err: BaseException) -> VideoUnavailableError:
    backend = os.environ.get('MUJOCO_GL', '')
    return VideoUnavailableError(
        f'{what} (MUJOCO_GL={backend!r}): {err}. Install OSMesa (Debian: apt-get install -y '
        'libosmesa6) and set MUJOCO_GL=osmesa before mujoco is imported, or use '
        'MUJOCO_GL=egl; or run without video.')


class _GifWriter:
    def __init__(self, path: pathlib.Path, fps: float) -> None:
        try:
            from PIL import Image
        except ImportError as err:  # Pillow comes with matplotlib, but may be absent
            raise VideoUnavailableError(f'writing {path.name} needs Pillow: {err}') from err
        self._image = Image
        self._path = path
        self._fps = fps
        self._frames: list = []

    def write(self, frame: np.ndarray) -> None:
        self._frames.append(self._image.fromarray(frame).quantize(colors=256))

    def close(self) -> None:
        if not self._frames:
            return
        self._frames[0].save(self._path, save_all=True, append_images=self._frames[1:],
                             duration=max(1, int(round(1000.0 / self._fps))), loop=0)


class _Mp4Writer:
    def __init__(self, path: pathlib.Path, fps: float, width: int, height: int) -> None:
        ffmpeg = shutil.which('ffmpeg')
        if ffmpeg is None:
            raise VideoUnavailableError(
                f'writing {path.name} needs ffmpeg on PATH; install it or use a .gif path')
        self._proc = subprocess.Popen(
            [ffmpeg, '-loglevel', 'error', '-y', '-f', 'rawvideo', '-pix_fmt', 'rgb24',
             '-s', f'{width}x{height}', '-r', f'{fps:g}', '-i', '-',
             '-pix_fmt', 'yuv420p', '-vcodec', 'libx264', str(path)],
            stdin=subprocess.PIPE)
        assert self._proc.stdin is not None  # stdin=PIPE: Popen made the pipe
        self._stdin = self._proc.stdin

    def write(self, frame: np.ndarray) -> None:
        self._stdin.write(np.ascontiguousarray(frame).tobytes())

    def close(self) -> None:
        self._stdin.close()
        if self._proc.wait() != 0:
            raise VideoUnavailableError(f'ffmpeg exited with status {self._proc.returncode}')


class VideoRecorder:
    """Render a camera that tracks the torso every few control periods.

    Args:
        model: the simulated model.
        path: output file, ``.gif`` or ``.mp4``.
        control_period: seconds per :meth:`capture` call.
        fps: frame rate of the video (frames are taken every ``round(1/(fps*period))``
            control periods; the file's rate is the rate actually captured).
    """

    def __init__(self, model: mujoco.MjModel, path: str | os.PathLike, *,
                 control_period: float, width: int = 480, height: int = 360,
                 fps: float = 25.0, track_body: str = 'torso') -> None:
        self.path = pathlib.Path(path)
        suffix = self.path.suffix.lower()
        if suffix not in ('.gif', '.mp4'):
            raise ValueError(f'video path must end in .gif or .mp4, got {str(self.path)!r}')
        if fps <= 0.0 or control_period <= 0.0:
            raise ValueError('video fps and control period must be > 0')
        if width < 1 or height < 1:
            raise ValueError(f'video size must be at least 1x1 px, got {width}x{height}')
        offw, offh = model.vis.global_.offwidth, model.vis.global_.offheight
        if width > offw or height > offh:
            raise ValueError(f'video size {width}x{height} exceeds the model off-screen buffer '
                             f'{offw}x{offh} (<visual><global offwidth/offheight>)')
        self.every = max(1, int(round(1.0 / (fps * control_period))))
        self.fps = 1.0 / (self.every * control_period)
        self.frames = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._renderer = mujoco.Renderer(model, height=height, width=width)
        except Exception as err:  # the GL back-ends raise ImportError, RuntimeError, ...
            raise _unavailable('off-screen rendering is unavailable', err) from err
        try:
            self._writer = (_GifWriter(self.path, self.fps) if suffix == '.gif'
                            else _Mp4Writer(self.path, self.fps, width, height))
        except VideoUnavailableError:
            self._renderer.close()
            raise
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self._camera.trackbodyid = model.body(track_body).id
        self._camera.distance = 1.2
        self._camera.elevation = -25.0
        self._camera.azimuth = 135.0
        self._calls = 0

    def capture(self, data: mujoco.MjData) -> None:
        """Call once per control period; renders every ``every``-th call."""
        if self._calls % self.every == 0:
            self._renderer.update_scene(data, camera=self._camera)
            self._writer.write(self._renderer.render())
            self.frames += 1
        self._calls += 1

    def close(self) -> pathlib.Path:
        """Finish the file and free the GL context; return the path written."""
        try:
            self._writer.close()
        finally:
            self._renderer.close()
        LOG.info('video: %d frames at %.1f fps -> %s', self.frames, self.fps, self.path)
        return self.path
