"""Quick leak guard (reliability battery c12): many short episodes in one process."""
import gc
import tracemalloc

import numpy as np
import psutil
import pytest

pytestmark = pytest.mark.sumo


def test_many_short_episodes_do_not_leak(make_env):
    import libsumo

    env = make_env(scenario="merge", n_agents=4, horizon=20)
    proc = psutil.Process()
    tracemalloc.start()
    fds = rss = snap = None
    for ep in range(50):
        env.reset(seed=ep)
        while not env.done:
            env.step(np.tile([0.5, 0.0], (4, 1)))
        if ep == 9:
            gc.collect()  # count only what survives a collection: garbage in cycles is not a leak
            fds, rss = proc.num_fds(), proc.memory_info().rss
            snap = tracemalloc.take_snapshot()
    gc.collect()
    grown = sum(s.size_diff for s in tracemalloc.take_snapshot().compare_to(snap, "filename") if "tracemalloc" not in str(s.traceback))
    tracemalloc.stop()
    assert grown < 50 * 1024
    assert proc.memory_info().rss - rss < 8 * 1024 * 1024
    assert proc.num_fds() == fds
    env.close()
    assert not libsumo.isLoaded()
