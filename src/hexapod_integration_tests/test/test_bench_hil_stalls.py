"""``bench_hil`` tells a stall behind a collection in the simulator from the others: the
node's log line of a pause and the benchmark's reading of it agree."""

import os
import pathlib
import threading

from benchmarks.bench_deadlines import Sampler
from benchmarks.bench_hil import _attributed_stalls, child_threads
from benchmarks.processes import StealSampler
from hexapod_hil.hil_node import gc_pause_line

STALL = ('[WARN] [hil_sim]: stall: bus_loop held up {ms:.1f} ms, from wall time 0.0 s '
         '(monotonic {at:.3f} s)')


def test_a_stall_inside_a_collection_is_told_apart(tmp_path: pathlib.Path) -> None:
    log = tmp_path / 'hil_sim.log'
    offset = 1.7e9
    log.write_text('\n'.join([
        STALL.format(ms=21.0, at=100.000),  # a 24 ms gen2 pause from 99.998 s covers it
        '[WARN] [hil_sim]: ' + gc_pause_line(100.022, 0.024, 2, offset),
        STALL.format(ms=30.0, at=200.000),  # nothing the collector did
        STALL.format(ms=25.0, at=10.0),  # before the soak started: left out
    ]) + '\n')
    stalls = _attributed_stalls(log, StealSampler(), Sampler({}), start=50.0)
    assert [(s['t_s'], s['kind']) for s in stalls] == [(50.0, 'gc'), (150.0, 'blocked')]
    assert stalls[0]['gc_ms'] == 21.0 and stalls[1]['gc_ms'] == 0.0


def test_each_stall_says_which_of_the_childs_threads_ran(tmp_path: pathlib.Path) -> None:
    """A per-thread sampler of the simulator's child: the thread on a CPU through a
    stall is named in it (here the physics ran 18 ms of a 21 ms bus-loop stall)."""
    log = tmp_path / 'hil_sim.log'
    log.write_text(STALL.format(ms=21.0, at=100.0) + '\n')
    sched = Sampler({}, {'hil-physics:7': (1, 7), 'dxl_emulator:8': (1, 8)})
    sched.samples['hil-physics:7'] = [(99.99, 1.000, 0.0), (100.03, 1.018, 0.001)]
    sched.samples['dxl_emulator:8'] = [(99.99, 0.500, 0.0), (100.03, 0.5002, 0.0)]
    stall, = _attributed_stalls(log, StealSampler(), sched, start=50.0)
    assert stall['threads_on_cpu_ms'] == {'hil-physics:7': 18.0}


def test_the_thread_map_names_every_thread_of_a_process() -> None:
    worker = threading.Thread(target=threading.Event().wait, args=(2.0,), daemon=True)
    worker.start()
    found = child_threads(os.getpid())
    assert (os.getpid(), worker.native_id) in found.values()
    assert all(name.endswith(f':{tid}') for name, (_, tid) in found.items())
    assert child_threads(None) == {}
