"""Work on a Dask cluster with a bounded window in flight (used by `ppclmp sweep` and `ppclmp batch`)."""
from __future__ import annotations

from typing import Any, Callable, Iterable


def run_windowed(client, items: Iterable[Any], submit: Callable[[Any], tuple[Any, Any]],
                 on_result: Callable[[Any, Any], None], *, extra: int = 1) -> None:
    """Submit `items` with at most 2·workers + `extra` in flight and hand each finished future to
    `on_result(future, context)` as it completes; `submit(item)` returns (future, context). Any
    exception (Ctrl-C included) cancels what is still in flight and is raised again."""
    from distributed import as_completed

    n_workers = max(1, len(client.scheduler_info().get("workers", {})))
    window = 2 * n_workers + extra
    queue = list(items)
    inflight: dict = {}

    def start():
        fut, context = submit(queue.pop(0))
        inflight[fut.key] = (fut, context)
        return fut

    try:
        ac = as_completed([start() for _ in range(min(window, len(queue)))])
        for fut in ac:
            _, context = inflight.pop(fut.key)
            on_result(fut, context)
            if queue:
                ac.add(start())
    except BaseException:
        client.cancel([f for f, _ in inflight.values()])
        raise
