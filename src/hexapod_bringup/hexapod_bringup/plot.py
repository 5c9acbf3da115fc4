"""``python -m hexapod_bringup.plot RUN``: what a recording shows, as PNG.

``RUN`` is a bag the ``record`` node wrote (its directory or one ``.mcap`` file). The
bag is decoded with the message definitions it carries (``mcap_ros2``), so this reads any
rosbag2 MCAP recording of the graph, the robot's included, without the project's message
code. Written beside it (or into ``--out``):

* ``tracking.png``: commanded (``cmd_vel``) against measured (``sim/odom``) vx, vy, wz;
  the same figure ``make sim`` draws, which ``run_sim`` now draws from its recording;
* ``torso_torques.png``: torso roll and pitch rates, the 18 joint torques the controller
  sent (``joint_effort_cmd``) and the safety-state changes seen on ``/diagnostics``.

:func:`recording_from_bag` turns a bag back into the :class:`~hexapod_bringup.scenario.
Recording` that ``run_sim`` builds live, so the report's figures can be recomputed from
the file (``compute_report``), and a test holds the two to the same numbers.
"""

from __future__ import annotations

import argparse
import bisect
import json
import logging
import pathlib
import sys
from typing import Any, Sequence

import numpy as np

from hexapod_bringup.scenario import Recording, StateChanges, plot_tracking
from hexapod_description.diagnostics import values_of

LOG = logging.getLogger('hexapod_bringup.plot')


def bag_files(run: pathlib.Path) -> list[pathlib.Path]:
    """The MCAP files of a bag directory in order, or the one file given."""
    if run.is_file():
        return [run]
    files = sorted(run.glob('*.mcap'), key=lambda p: (len(p.name), p.name))
    if not files:
        raise FileNotFoundError(f'no .mcap file in {run}')
    return files


def read_topics(run: pathlib.Path, suffixes: Sequence[str],
                clock: str = 'log') -> dict[str, list[tuple[float, Any]]]:
    """Decoded messages per topic suffix (``/sim/odom`` matches ``/robot/sim/odom``), each
    as (time in s, message) in time order; ``clock`` ``'log'`` (receipt) or ``'publish'``
    (the publisher's send time)."""
    if clock not in ('log', 'publish'):
        raise ValueError(f"clock must be 'log' or 'publish', not {clock!r}")
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list[tuple[float, Any]]] = {s: [] for s in suffixes}
    for path in bag_files(run):
        with open(path, 'rb') as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            for _schema, channel, message, decoded in reader.iter_decoded_messages():
                for suffix in suffixes:
                    if channel.topic == suffix or channel.topic.endswith(suffix):
                        ns = message.log_time if clock == 'log' else message.publish_time
                        out[suffix].append((ns * 1e-9, decoded))
    for messages in out.values():
        messages.sort(key=lambda m: m[0])
    return out


def _stamp(msg: Any) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def profile_start(run: pathlib.Path) -> float | None:
    """The sim time the profile started, from the ``report.json`` beside the bag."""
    folder = run if run.is_dir() else run.parent
    for report in (folder.parent / 'report.json', folder / 'report.json'):
        if report.is_file():
            value = json.loads(report.read_text()).get('profile_start_sim_s')
            return None if value is None else float(value)
    return None


def recording_from_bag(run: pathlib.Path, start_s: float | None = None,
                       duration_s: float | None = None) -> Recording:
    """The run as ``run_sim`` records it live: one sample per ``sim/odom`` message from
    ``start_s`` (default: the first one) for ``duration_s``, with the latest ``cmd_vel``
    received by then, and the controllers' safety-state changes."""
    # Send times: receipt times would pair a sample with a later command wherever the
    # recorder lagged the bridge's topics (odometry, clock) behind the scenario's.
    topics = read_topics(run, ('/sim/odom', '/cmd_vel'), clock='publish')
    odom, cmds = topics['/sim/odom'], topics['/cmd_vel']
    if not odom:
        raise ValueError(f'{run} has no sim/odom messages')
    start = _stamp(odom[0][1]) if start_s is None else start_s
    cmd_times = [t for t, _ in cmds]
    rec = Recording()
    for sent_s, msg in odom:
        t = _stamp(msg) - start
        if t < 0.0 or (duration_s is not None and t >= duration_s):
            continue
        # The scenario answers each odometry sample with that instant's command.
        k = bisect.bisect_right(cmd_times, sent_s)
        k = min(k, len(cmds) - 1)
        c = cmds[k][1] if cmds else None
        cmd = (c.linear.x, c.linear.y, c.angular.z) if c is not None else (0.0, 0.0, 0.0)
        p, q, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
        rec.append(t, cmd, (p.x, p.y, p.z),
                   (tw.linear.x, tw.linear.y, tw.angular.z, tw.angular.x, tw.angular.y),
                   1.0 - 2.0 * (q.x * q.x + q.y * q.y))
    changes = StateChanges()
    for log_s, array in read_topics(run, ('/diagnostics',))['/diagnostics']:
        for status in array.status:
            event = changes.event(log_s - start, status.name,
                                  values_of(status), status.message)
            if event is not None:
                rec.events.append(event)
    return rec


def plot_torso_and_torques(run: pathlib.Path, rec: Recording, path: pathlib.Path,
                           start_s: float) -> None:
    """Roll / pitch rates, joint torques and state changes over the profile's time."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    efforts = read_topics(run, ('/joint_effort_cmd',))['/joint_effort_cmd']
    fig, (rates, torques) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    t, vel = np.asarray(rec.t), np.asarray(rec.vel)
    if t.size:
        rates.plot(t, vel[:, 3], lw=0.8, label='roll rate')
        rates.plot(t, vel[:, 4], lw=0.8, label='pitch rate')
    rates.set_ylabel('torso rate [rad/s]')
    rates.legend(loc='upper right', fontsize=8)
    if efforts:
        et = np.array([s for s, _ in efforts]) - start_s
        tau = np.array([list(m.effort) for _, m in efforts])
        torques.plot(et, tau, lw=0.6)
    torques.set_ylabel('joint torque sent [N m]')
    torques.set_xlabel('sim time [s]')
    for ax in (rates, torques):
        ax.grid(alpha=0.3)
        for event in rec.events:
            ax.axvline(event['t'], color='tab:red', lw=0.8, ls=':')
    for event in rec.events:
        rates.annotate(f'{event["node"].split(":")[0]} {event["state"]}', (event['t'], 0.0),
                       fontsize=7, rotation=90, color='tab:red')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_recording(run: pathlib.Path, out: pathlib.Path, title: str = '',
                   start_s: float | None = None,
                   reference: Recording | None = None) -> list[pathlib.Path]:
    """Both figures of a recording into ``out`` (``reference``: a no-ROS run drawn beside
    it, as ``make sim`` does); returns their paths."""
    start = profile_start(run) if start_s is None else start_s
    rec = recording_from_bag(run, start)
    if len(rec.t) < 2:
        raise ValueError(f'{run}: fewer than two sim/odom samples after {start} s')
    out.mkdir(parents=True, exist_ok=True)
    tracking, torso = out / 'tracking.png', out / 'torso_torques.png'
    plot_tracking(rec, str(tracking), title or f'{run.name}: commanded vs measured',
                  reference=reference)
    plot_torso_and_torques(run, rec, torso, start if start is not None else rec.t[0])
    return [tracking, torso]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m hexapod_bringup.plot',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('run', type=pathlib.Path, help='bag directory or .mcap file')
    parser.add_argument('--out', type=pathlib.Path, default=None,
                        help='where the PNGs go (default: beside the bag)')
    parser.add_argument('--start', type=float, default=None,
                        help='sim time the profile started (default: report.json beside '
                             'the bag, else the first sim/odom message)')
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format='[plot] %(message)s')
    out = args.out or (args.run if args.run.is_dir() else args.run.parent).parent
    try:
        for path in plot_recording(args.run, out, start_s=args.start):
            LOG.info('wrote %s', path)
    except (FileNotFoundError, ValueError) as exc:
        LOG.error('%s', exc)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
