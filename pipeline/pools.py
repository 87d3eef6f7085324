"""The local process pool of `ppclmp batch` and `ppclmp sweep`, its life written once."""
from __future__ import annotations

import multiprocessing
import signal
from contextlib import contextmanager


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextmanager
def spawn_pool(workers: int):
    """A spawn-context pool of `workers` processes that leave Ctrl-C to the parent. After the
    block it is closed and joined; if the block raises (Ctrl-C included) it is terminated at once,
    mid-task (what a task had already written stays), and joined."""
    pool = multiprocessing.get_context("spawn").Pool(processes=workers, initializer=_ignore_sigint)
    try:
        yield pool
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
