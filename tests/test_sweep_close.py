"""The sweep engine's close: the workers' heartbeats stop before the cluster closes them,
so that no heartbeat is in flight when the scheduler drops a worker's connections (it
failed with a CommClosedError that the worker printed as a traceback at the end of
`cpgwalk robustness` and `cpgwalk figures` on a loaded host)."""

from walker_sim.sweep.engine import Sweep
from walker_sim.sweep.worker import stop_heartbeat


def _double(x):
    return 2 * x


def test_stop_heartbeat_stops_the_workers_periodic_heartbeat_only():
    class Callback:
        running = True

        def stop(self):
            self.running = False

    class Worker:
        periodic_callbacks = {'heartbeat': Callback(), 'other': Callback()}

    w = Worker()
    assert stop_heartbeat(w) is True
    assert not w.periodic_callbacks['heartbeat'].running
    assert w.periodic_callbacks['other'].running
    assert stop_heartbeat(object()) is False and stop_heartbeat(None) is False


def test_closing_a_local_cluster_stops_the_heartbeats_first_and_prints_nothing(tmp_path,
                                                                             capfd):
    stopped = []
    with Sweep(str(tmp_path), workers=1, warmup=(), progress=False) as sweep:
        assert [r.value for r in sweep.map(_double, [{'x': 1}, {'x': 2}])] == [2, 4]
        client = sweep.client
        quiet = sweep._quiet_workers

        def spy():
            quiet()
            stopped.append(client.run(lambda dask_worker: dask_worker.periodic_callbacks[
                'heartbeat'].is_running()))
        sweep._quiet_workers = spy
    assert sweep.client is None and sweep.cluster is None
    assert stopped and list(stopped[0].values()) == [False]
    err = capfd.readouterr().err
    assert 'Traceback' not in err and 'CommClosedError' not in err, err
