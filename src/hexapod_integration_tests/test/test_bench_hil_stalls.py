"""``bench_hil`` tells a stall behind a collection in the simulator from the others: the
node's log line of a pause and the benchmark's reading of it agree."""

import pathlib

from benchmarks.bench_deadlines import Sampler
from benchmarks.bench_hil import _attributed_stalls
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
