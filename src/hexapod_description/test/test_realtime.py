"""HEXAPOD_REALTIME: parsing, and what the kernel reports after applying it (in a child)."""

import json
import os
import subprocess
import sys

import pytest

from hexapod_description.realtime import (KernelWorkerBoost, RealtimeError, RealtimeSettings,
                                          from_environment, unbound_kernel_workers)


def test_full_text_parses_and_round_trips() -> None:
    settings = RealtimeSettings.parse('priority=80, cpus=2-3:5, lock_memory=1, gc=freeze')
    assert settings == RealtimeSettings(priority=80, cpus=(2, 3, 5), lock_memory=True,
                                        freeze_gc=True)
    assert RealtimeSettings.parse(settings.to_text()) == settings
    assert not RealtimeSettings.parse('').requested
    assert from_environment({}) == RealtimeSettings()


@pytest.mark.parametrize(('text', 'message'), [
    ('priority=100', 'priority must be 0-99'),
    ('priority=-1', 'priority must be 0-99'),
    ('cpus=3-1', 'not a CPU range'),
    ('cpus=a', 'not a CPU list'),
    ('lock_memory=yes', 'lock_memory must be 0 or 1'),
    ('gc=off', 'gc must be freeze or default'),
    ('prio=5', "unknown key 'prio'"),
    ('priority', 'not key=value'),
])
def test_bad_text_is_refused_naming_the_problem(text: str, message: str) -> None:
    with pytest.raises(RealtimeError, match=message):
        RealtimeSettings.parse(text)


CHILD = '''
import gc, json, os
from hexapod_description.realtime import RealtimeSettings, prepare, raise_priority, settle_gc
settings = RealtimeSettings.parse(os.environ['TEXT'])
notes = prepare(settings) + settle_gc(settings) + raise_priority(settings)
print(json.dumps({'notes': notes, 'policy': os.sched_getscheduler(0),
                  'priority': os.sched_getparam(0).sched_priority,
                  'cpus': sorted(os.sched_getaffinity(0)), 'frozen': gc.get_freeze_count()}))
'''


def test_applied_settings_are_what_the_kernel_reports_or_the_refusal_is_said() -> None:
    """As root (this VM, the robot's systemd unit with LimitRTPRIO) the settings take; as
    a plain user the node is told why not, and runs on with normal scheduling."""
    cpu = min(os.sched_getaffinity(0))
    env = {**os.environ, 'TEXT': f'priority=5,cpus={cpu},lock_memory=1,gc=freeze'}
    out = subprocess.run([sys.executable, '-c', CHILD], env=env, capture_output=True,
                         text=True, timeout=60, check=True).stdout
    got = json.loads(out)
    notes = ' | '.join(got['notes'])
    assert got['cpus'] == [cpu] and f'CPU affinity [{cpu}]' in notes
    if 'SCHED_FIFO priority 5 refused' in notes:
        assert got['policy'] == os.SCHED_OTHER and 'CAP_SYS_NICE' in notes
    else:
        assert got['policy'] == os.SCHED_FIFO and got['priority'] == 5, notes
    assert 'memory locked' in notes or 'memory lock refused' in notes
    assert got['frozen'] > 1000 and 'gc frozen' in notes


PUBLICATION_PROBE = '''
import os, rclpy
from hexapod_description.ros_spin import PUBLICATION_MODE_ENV, init_without_signal_handlers
init_without_signal_handlers(['probe'])
print(os.environ.get(PUBLICATION_MODE_ENV))
rclpy.try_shutdown()
'''


@pytest.mark.parametrize('preset, expected', [(None, 'ASYNCHRONOUS'),
                                              ('SYNCHRONOUS', 'SYNCHRONOUS')])
def test_nodes_publish_asynchronously_unless_the_environment_says(preset, expected) -> None:
    """A node's publish() never waits on a dead peer's shared-memory port (issue 12)."""
    env = {k: v for k, v in os.environ.items() if k != 'RMW_FASTRTPS_PUBLICATION_MODE'}
    if preset is not None:
        env['RMW_FASTRTPS_PUBLICATION_MODE'] = preset
    out = subprocess.run([sys.executable, '-c', PUBLICATION_PROBE], env=env, check=True,
                         capture_output=True, text=True, timeout=120).stdout
    assert out.strip().splitlines()[-1] == expected


THREADS_CHILD = '''
import json, os, threading
from hexapod_description.realtime import RealtimeSettings, prepare, raise_priority
settings = RealtimeSettings.parse('priority=4')
prepare(settings)
started, stop = threading.Event(), threading.Event()
def wait():
    started.set()
    stop.wait()
before = threading.Thread(target=wait)
before.start()
started.wait()
during = os.sched_getscheduler(before.native_id)
notes = raise_priority(settings)
after = threading.Thread(target=stop.wait)
after.start()
policies = [os.sched_getscheduler(t.native_id) for t in (before, after)]
stop.set()
print(json.dumps({'notes': notes, 'during': during, 'policies': policies,
                  'main': os.sched_getscheduler(0)}))
'''


def test_the_priority_comes_after_start_up_for_every_thread_made_before_and_after() -> None:
    """Start-up runs at normal priority (prepare sets none); raise_priority lifts the
    threads that exist (the DDS threads of rclpy.init) and those made later inherit."""
    out = subprocess.run([sys.executable, '-c', THREADS_CHILD], capture_output=True,
                         text=True, timeout=60, check=True).stdout
    got = json.loads(out)
    assert got['during'] == os.SCHED_OTHER, 'no real-time priority during start-up'
    if 'refused' in got['notes'][0]:
        assert got['policies'] == [os.SCHED_OTHER] * 2 and 'CAP_SYS_NICE' in got['notes'][0]
    else:
        assert got['main'] == os.SCHED_FIFO
        assert got['policies'] == [os.SCHED_FIFO, os.SCHED_FIFO], got['notes']
        assert '(2 threads)' in got['notes'][0]


def _fake_proc(root, tasks: dict[int, tuple[str, int]]):
    """A /proc with ``pid: (comm, ppid)`` entries (and a non-process entry)."""
    for pid, (comm, ppid) in tasks.items():
        (root / str(pid)).mkdir()
        (root / str(pid) / 'comm').write_text(comm + '\n')
        (root / str(pid) / 'stat').write_text(f'{pid} ({comm}) S {ppid} 0 0 0\n')
    (root / 'self').mkdir()
    return root


class FakeScheduler:
    """Per-PID policies; PIDs in ``refuse`` raise EPERM, as without CAP_SYS_NICE."""

    def __init__(self, policies: dict[int, int], refuse=()) -> None:
        self.policies, self.refuse, self.priorities = dict(policies), set(refuse), {}

    def get(self, pid: int) -> int:
        if pid not in self.policies:
            raise ProcessLookupError(pid)
        return self.policies[pid]

    def set(self, pid: int, policy: int, param) -> None:
        if pid in self.refuse:
            raise PermissionError(1, 'Operation not permitted')
        if pid not in self.policies:
            raise ProcessLookupError(pid)
        self.policies[pid], self.priorities[pid] = policy, param.sched_priority


def test_only_the_unbound_kernel_workers_are_raised_and_put_back(tmp_path) -> None:
    proc = _fake_proc(tmp_path, {
        10: ('kworker/u8:2-events_unbound', 2), 11: ('kworker/u8:5', 2),
        12: ('kworker/0:1-events', 2),          # a per-CPU worker: left alone
        13: ('kworker/u8:fake', 999),           # a user process with a worker's name
        14: ('kworker/u9:0', 2),                # already real-time (someone else's)
        15: ('python', 1)})
    sched = FakeScheduler({10: os.SCHED_OTHER, 11: os.SCHED_OTHER, 12: os.SCHED_OTHER,
                           13: os.SCHED_OTHER, 14: os.SCHED_FIFO, 15: os.SCHED_OTHER})
    assert unbound_kernel_workers(proc) == [10, 11, 14]
    boost = KernelWorkerBoost(1, proc, sched.set, sched.get)
    assert boost.apply() == [10, 11] and boost.found == 3
    assert sched.priorities == {10: 1, 11: 1} and sched.policies[14] == os.SCHED_FIFO
    assert boost.apply() == []  # nothing new
    (proc / '16').mkdir()
    (proc / '16' / 'comm').write_text('kworker/u8:7\n')
    (proc / '16' / 'stat').write_text('16 (kworker/u8:7) I 2 0 0\n')
    sched.policies[16] = os.SCHED_OTHER
    assert boost.apply() == [16]  # a worker the kernel made since
    boost.restore()
    assert {pid: sched.policies[pid] for pid in (10, 11, 14, 16)} == {
        10: os.SCHED_OTHER, 11: os.SCHED_OTHER, 14: os.SCHED_FIFO, 16: os.SCHED_OTHER}
    assert boost.boosted == set()


def test_a_refused_boost_is_said_and_the_rest_go_on(tmp_path) -> None:
    proc = _fake_proc(tmp_path, {20: ('kworker/u8:0', 2), 21: ('kworker/u8:1', 2)})
    sched = FakeScheduler({20: os.SCHED_OTHER, 21: os.SCHED_OTHER}, refuse={20})
    boost = KernelWorkerBoost(1, proc, sched.set, sched.get)
    assert boost.apply() == [21]
    assert 'kernel worker 20' in boost.refused and 'not permitted' in boost.refused


def test_a_proc_without_kernel_threads_is_counted_as_none_found(tmp_path) -> None:
    """A container's PID namespace shows no kthreadd children: nothing raised, found 0."""
    proc = _fake_proc(tmp_path, {1: ('sh', 0), 7: ('python', 1)})
    sched = FakeScheduler({1: os.SCHED_OTHER, 7: os.SCHED_OTHER})
    boost = KernelWorkerBoost(1, proc, sched.set, sched.get)
    assert boost.apply() == [] and boost.found == 0 and not boost.refused


@pytest.mark.parametrize('priority', [0, 100])
def test_a_kernel_worker_priority_out_of_range_is_refused(priority: int) -> None:
    with pytest.raises(RealtimeError, match='1-99'):
        KernelWorkerBoost(priority)


def test_gc_pauses_are_timed_per_generation_on_the_given_clock() -> None:
    """Each collection's pause lands in its generation, measured on the injected clock."""
    import gc

    from hexapod_description.realtime import GcPauses

    ticks = iter(range(0, 10_000, 7))  # every reading 7 ms after the last
    pauses = GcPauses(clock=lambda: next(ticks) / 1000.0).install()
    try:
        before = list(pauses.counts)
        gc.collect(0)
        gc.collect(2)
    finally:
        pauses.remove()
    assert pauses._on_gc not in gc.callbacks
    assert pauses.counts[0] - before[0] >= 1 and pauses.counts[2] - before[2] >= 1
    assert pauses.max_s[2] == pytest.approx(0.007) and pauses.over_5ms >= 2
    assert pauses.longest_at is not None
    assert 'gen2' in pauses.summary() and '7.0 ms' in pauses.summary()
    long = pauses.unread_long()  # each over 5 ms, with its end and generation, once
    assert len(long) == pauses.over_5ms and {g for _, _, g in long} >= {0, 2}
    assert all(length == pytest.approx(0.007) for _, length, _ in long)
    assert [end for end, _, _ in long] == sorted(end for end, _, _ in long)
    assert pauses.unread_long() == []
    counted = list(pauses.counts)
    gc.collect()  # removed: not counted any more
    assert pauses.counts == counted


def test_a_freezes_collection_is_counted_apart_from_the_loops(monkeypatch) -> None:
    """A node's collection before its freeze is no loop pause: ``freezes``, not gen2."""
    import gc

    from hexapod_description.realtime import GcPauses, RealtimeSettings, refreeze

    monkeypatch.setattr(gc, 'freeze', lambda: None)  # this test process stays as it is
    ticks = iter(range(0, 10_000, 7))
    pauses = GcPauses(clock=lambda: next(ticks) / 1000.0).install()
    try:
        refreeze(RealtimeSettings(freeze_gc=True), 'activate')
        frozen = list(pauses.counts)
        gc.collect(2)
    finally:
        pauses.remove()
    assert pauses.freezes == 1 and pauses.freeze_max_s == pytest.approx(0.007)
    assert frozen[2] == 0 and pauses.counts[2] == 1
    assert pauses.summary().endswith('; 1 freezes (max 7.0 ms)')


REFREEZE_CHILD = '''
import gc, json
from hexapod_description.realtime import RealtimeSettings, refreeze, settle_gc
on, off = RealtimeSettings(freeze_gc=True), RealtimeSettings()
first = settle_gc(on)
start = gc.get_freeze_count()
built = [[i] for i in range(5000)]  # what a configure builds and keeps
walked = lambda: any(o is built for g in (0, 1, 2) for o in gc.get_objects(g))
before = walked()
skipped = refreeze(off, 'activate')
unchanged = gc.get_freeze_count()
again = refreeze(on, 'activate')
print(json.dumps({'first': first, 'start': start, 'before': before, 'skipped': skipped,
                  'unchanged': unchanged, 'again': again, 'after': gc.get_freeze_count(),
                  'walked': walked()}))
'''


def test_refreeze_takes_what_was_built_after_start_up_out_of_the_collections() -> None:
    """The objects a node builds after its start-up freeze (a driver's configure) are
    walked by every full collection until the node freezes again; ``gc=default`` leaves
    the collector alone."""
    out = subprocess.run([sys.executable, '-c', REFREEZE_CHILD], capture_output=True,
                         text=True, timeout=60, check=True).stdout
    got = json.loads(out)
    assert got['first'] == [f"gc frozen after start-up: {got['start']} objects "
                            f"({got['start']} new)"]
    assert got['before'] and got['skipped'] == [] and got['unchanged'] == got['start']
    more = got['after'] - got['start']
    assert more >= 5001 and not got['walked']
    assert got['again'] == [f"gc frozen after activate: {got['after']} objects ({more} new)"]
