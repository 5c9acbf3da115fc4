"""GraphRunner with real node processes: start, supervise, stop cleanly, report a death."""

import dataclasses
import logging
import os
import signal
import time

import pytest

from hexapod_bringup.graph import GraphRunner, LOG, load_graph, parse_graph


def wait_for(predicate, limit_s: float) -> bool:
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


def test_graph_starts_supervises_and_stops_with_sigint(tmp_path) -> None:
    runner = GraphRunner(load_graph('sim_baseline'), log_dir=tmp_path)
    runner.start()
    try:
        time.sleep(3.0)
        assert runner.poll() is None
        assert all(runner.alive().values())
    finally:
        codes = runner.stop()
    # Every node handled SIGINT itself (exit 0) rather than being killed.
    assert codes == {'rtmg_node': 0, 'sim_bridge': 0}, codes
    assert (tmp_path / 'sim_bridge.log').stat().st_size > 0


def test_a_dead_required_node_stops_the_graph_with_its_name(tmp_path) -> None:
    runner = GraphRunner(load_graph('sim_baseline'), log_dir=tmp_path)
    runner.start()
    try:
        time.sleep(2.0)
        os.killpg(runner.pids()['rtmg_node'], signal.SIGKILL)
        assert wait_for(lambda: runner.poll() is not None, 10.0)
        assert 'rtmg_node' in runner.poll()
    finally:
        codes = runner.stop()
    assert codes['rtmg_node'] == -signal.SIGKILL
    assert codes['sim_bridge'] == 0


def test_a_nodes_realtime_entry_reaches_its_process(tmp_path) -> None:
    """robot.yaml's ``realtime:`` lines: the node gets the scheduling (as root, as here, or
    with the systemd unit's LimitRTPRIO), or says in its log why not."""
    graph = parse_graph({'name': 'rt', 'nodes': [
        {'name': 'rtmg_node', 'package': 'hexapod_rtmg', 'executable': 'rtmg_node',
         'realtime': 'priority=3,gc=freeze'}]})
    runner = GraphRunner(graph, log_dir=tmp_path)
    runner.start()
    log = tmp_path / 'rtmg_node.log'
    try:
        assert wait_for(lambda: 'real-time: gc frozen' in log.read_text(), 30.0), \
            log.read_text()[-2000:]
        policy = os.sched_getscheduler(runner.pids()['rtmg_node'])
    finally:
        codes = runner.stop()
    text = log.read_text()
    if 'SCHED_FIFO priority 3 refused' in text:
        assert policy == os.SCHED_OTHER
    else:
        assert 'real-time: SCHED_FIFO priority 3' in text and policy == os.SCHED_FIFO, text
    assert codes == {'rtmg_node': 0}


def test_kernel_workers_run_real_time_while_the_graph_runs_and_normal_after(
        tmp_path, caplog) -> None:
    """``kernel_worker_priority`` (robot.yaml, hil.yaml): the kernel's unbound workers are at
    SCHED_FIFO while the graph runs (or the refusal is logged) and back to normal after."""
    caplog.set_level(logging.WARNING, logger=LOG.name)
    graph = parse_graph({'name': 'kw', 'kernel_worker_priority': 1, 'nodes': [
        {'name': 'rtmg_node', 'package': 'hexapod_rtmg', 'executable': 'rtmg_node'}]})
    runner = GraphRunner(graph, log_dir=tmp_path)
    runner.start()
    try:
        boost = runner.kernel_worker_boost
        assert boost is not None
        raised = set(boost.boosted)
        during = {}
        for pid in raised:
            try:
                during[pid] = os.sched_getscheduler(pid)
            except ProcessLookupError:  # retired meanwhile
                pass
    finally:
        runner.stop()
    assert runner.kernel_worker_boost is None
    if boost.refused and not raised:
        return  # no CAP_SYS_NICE: said in the log, the graph ran on
    if not boost.found:
        assert 'none visible in /proc' in caplog.text
        pytest.skip('no kernel workers in this PID namespace (said in the log)')
    assert raised and set(during.values()) == {os.SCHED_FIFO}
    after = []
    for pid in raised:
        try:
            after.append(os.sched_getscheduler(pid))
        except ProcessLookupError:
            pass
    assert set(after) <= {os.SCHED_OTHER}


def test_a_lockstep_run_drops_the_graphs_real_time_settings() -> None:
    """The sim graphs ask for SCHED_FIFO for their real-time runs; stepped in lockstep the
    bridge and its controller never sleep, so at SCHED_FIFO they would starve everything
    else on the machine (the test's own subscribers lost two thirds of their samples)."""
    graph = load_graph('sim_policy')
    assert {n.name: n.realtime for n in graph.nodes} == {
        'sim_bridge': 'priority=85,gc=freeze', 'policy_node': 'priority=80,gc=freeze'}
    assert GraphRunner(graph).graph.nodes == graph.nodes
    lockstep = GraphRunner(graph, node_overrides={'sim_bridge': {'mode': 'lockstep'}})
    assert [n.realtime for n in lockstep.graph.nodes] == ['', '']
    assert [dataclasses.replace(n, realtime='x') for n in lockstep.graph.nodes] == \
        [dataclasses.replace(n, realtime='x') for n in graph.nodes]  # nothing else changed
    realtime = GraphRunner(graph, node_overrides={'sim_bridge': {'mode': 'realtime'}})
    assert realtime.graph.nodes == graph.nodes
