r"""The dataset stage's worker pools: shards of frames rendered by :class:`RenderWorker`\ s.

:class:`SerialPool` renders them one after another in this process (``--serial``);
:class:`RayPool` spreads them over Ray actors, one per worker, each reserving its Cycles threads
(a local Ray instance unless an address or ``RAY_ADDRESS`` names a cluster). Both hand every
finished shard to the driver's ``done`` callback, which writes its files; a shard whose worker
died is rendered again, at most :data:`MAX_SHARD_ATTEMPTS` times, with the same bytes.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import os
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from pipeline.errors import ConfigError, InputError, UserError
from pipeline.files.provenance import provenance
from pipeline.stages.common import RenderFailed
from pipeline.stages.render_worker import (
    FlightOrder,
    RenderWorker,
    RunInputs,
    Shard,
    ShardResult,
    WorldFile,
)

log = logging.getLogger(__name__)

#: renders of one shard (or flights of one closed-loop flight) before the job stops (a rerun
#: resumes)
MAX_SHARD_ATTEMPTS = 4
#: how long a killed worker may take to come back before the job goes on without it [s], and
#: the pause between two pings of it [s]
RESTART_WAIT_S, RESTART_PAUSE_S = 120.0, 0.5

#: ``done(order, listing, pull)``: a flown flight's listing (``RenderWorker.fly``'s reply) and
#: ``pull(relative paths)`` → [(relative path, bytes)] from the worker that flew it
FlightDone = Callable[
    [FlightOrder, dict[str, Any], Callable[[list[str]], list[tuple[str, bytes]]]], None
]


class SerialPool:
    """Shards rendered one after another by one worker in this process."""

    def __init__(self, threads: int, recycle_frames: int) -> None:
        self.worker = RenderWorker(threads, recycle_frames)
        self.n_workers = 1

    def run(self, shards: list[Shard], inputs: Callable[[Shard], tuple[RunInputs, WorldFile]],
            done: Callable[[ShardResult], None]) -> None:  # fmt: skip
        for shard in shards:
            for attempt in range(MAX_SHARD_ATTEMPTS):
                try:
                    done(self.worker.render(shard, *inputs(shard)))
                    break
                except RuntimeError as e:  # the server died: once more
                    log.warning("%s shard %d: %s (attempt %d)", shard.flight, shard.index, e,
                                attempt + 1)  # fmt: skip
            else:
                raise RenderFailed(f"{shard.flight}: shard {shard.index} failed "
                                   f"{MAX_SHARD_ATTEMPTS} times; rerunning resumes")  # fmt: skip

    def fly(self, orders: list[FlightOrder], done: FlightDone) -> None:
        """Fly every order in turn; ``done(order, listing, pull)`` writes each flight's files."""
        for order in orders:  # (a server that dies is restarted in the flight, then a
            # RenderFailed: in this process there is no worker to lose)
            try:
                done(order, self.worker.fly(order),
                     functools.partial(self.worker.pull, order.name))  # fmt: skip
            finally:
                self.worker.drop(order.name)

    def close(self) -> None:
        self.worker.close()


class RayPool:
    """Shards spread over ``n_workers`` Ray actors; a shard whose worker died is resubmitted."""

    def __init__(self, n_workers: int | None, threads: int, recycle_frames: int,
                 address: str | None) -> None:  # fmt: skip
        try:
            import ray
        except ImportError:  # pragma: no cover - ray is a dependency
            raise ConfigError("ray is not installed (pip install 'ray[default]')") from None
        self.ray = ray
        local = address is None and not os.environ.get("RAY_ADDRESS")
        kwargs: dict[str, Any] = dict(include_dashboard=False, log_to_driver=False,
                                      configure_logging=False)  # fmt: skip
        if local:
            cpus = os.cpu_count() or 1
            want = (n_workers or max(1, cpus // threads)) * threads
            kwargs["num_cpus"] = max(cpus, want)
            # Ray starts its workers at nice 15: beside any other work (a second job, a test
            # suite) the renders got a few percent of the CPU and the job ran 10-20 x longer.
            # The workers are the job here; they run at the driver's priority.
            kwargs["_system_config"] = {"worker_niceness": 0}
        try:
            # "local": a new instance, even where another one runs on this machine (address
            # None would join it, and refuse these keys)
            ray.init(address="local" if local else address, **kwargs)
        except (ConnectionError, RuntimeError, ValueError) as e:
            first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            where = address or os.environ.get("RAY_ADDRESS") or "a local instance"
            raise InputError(f"cannot connect to Ray at {where}: {first}") from None
        total = int(ray.cluster_resources().get("CPU", 0))
        self.n_workers = n_workers or max(1, total // threads)
        if self.n_workers * threads > total:
            ray.shutdown()
            raise InputError(
                f"the Ray cluster has {total} CPUs: {self.n_workers} workers × {threads} threads "
                "do not fit (ask fewer --workers or fewer threads_per_worker)"
            )
        self.remote = ray.remote(RenderWorker).options(
            num_cpus=threads, max_restarts=MAX_SHARD_ATTEMPTS, max_task_retries=0
        )
        self.actors: list[Any] = [
            self.remote.remote(threads, recycle_frames) for _ in range(self.n_workers)
        ]
        mine = provenance()
        for info in ray.get([a.info.remote() for a in self.actors]):
            if info["provenance"] != mine:
                raise InputError(f"Ray worker {info['worker']} runs other code or packages "
                                 f"({info['provenance']['code_revision']}, the driver "
                                 f"{mine['code_revision']}): install the same commit on every node")  # fmt: skip  # noqa: E501
        self.refs: dict[tuple[str, str], Any] = {}

    def _ref(self, key: tuple[str, str], obj: Any) -> Any:
        """One object-store copy of ``obj`` (a flight's inputs, a world) for every worker."""
        if key not in self.refs:
            self.refs[key] = self.ray.put(obj)
        return self.refs[key]

    def run(self, shards: list[Shard], inputs: Callable[[Shard], tuple[RunInputs, WorldFile]],
            done: Callable[[ShardResult], None]) -> None:  # fmt: skip
        """Render every shard; ``done(result)`` writes each one's files."""

        def submit(actor: Any, shard: Shard) -> Any:
            run, world = inputs(shard)
            run_ref = self._ref(("run", run.name + run.digest), run)
            world_ref = self._ref(("world", world.key), world)
            return actor.render.remote(shard, run_ref, world_ref)

        self._dispatch(shards, submit, lambda actor, shard, result: done(result),
                       lambda shard: f"{shard.flight} shard {shard.index}")  # fmt: skip

    def fly(self, orders: list[FlightOrder], done: FlightDone) -> None:
        """Fly the orders, one flight per worker at a time; ``done(order, listing, pull)``
        writes each flight's files, pulled from the worker that flew it."""

        def finish(actor: Any, order: FlightOrder, listing: dict[str, Any]) -> None:
            try:
                done(order, listing,
                     lambda rels: self.ray.get(actor.pull.remote(order.name, rels)))  # fmt: skip
            finally:
                with contextlib.suppress(Exception):
                    self.ray.get(actor.drop.remote(order.name))

        self._dispatch(orders, lambda actor, order: actor.fly.remote(order), finish,
                       lambda order: order.name)  # fmt: skip

    def _dispatch(
        self, items: list[Any], submit: Callable[[Any, Any], Any],
        finish: Callable[[Any, Any, Any], None], label: Callable[[Any], str],
    ) -> None:  # fmt: skip
        """Each item to an idle actor (``submit`` → an object ref); ``finish(actor, item,
        result)`` when it is done. An item whose actor died, or whose task failed otherwise
        than with a user error, is resubmitted (at most :data:`MAX_SHARD_ATTEMPTS` times).

        An actor Ray reports unavailable (killed, not yet restarted: on a loaded machine that
        takes seconds, and every task sent meanwhile fails at once) gets no work until it
        answers a ping again; one that stays unreachable for :data:`RESTART_WAIT_S` is left out.
        """
        from ray.exceptions import ActorUnavailableError, RayActorError, RayTaskError

        pending = deque((x, 0) for x in items)
        idle = deque(self.actors)
        inflight: dict[Any, tuple[Any, Any, int]] = {}
        pings: dict[Any, tuple[Any, float]] = {}  # ping ref -> (actor, give up at [monotonic s])
        while pending or inflight:
            while pending and idle:
                item, attempts = pending.popleft()
                actor = idle.popleft()
                inflight[submit(actor, item)] = (actor, item, attempts)
            if not inflight and not pings:
                raise RenderFailed("every Ray worker is unreachable; rerunning resumes")
            ready, _ = self.ray.wait([*inflight, *pings], num_returns=1)
            if ready[0] in pings:
                actor, until = pings.pop(ready[0])
                self._pinged(ready[0], actor, until, idle, pings)
                continue
            actor, item, attempts = inflight.pop(ready[0])
            try:
                finish(actor, item, self.ray.get(ready[0]))
            except RayTaskError as e:
                cause = getattr(e, "cause", None)
                if isinstance(cause, UserError):
                    raise type(cause)(str(cause)) from None
                self._retry(pending, item, attempts, label(item),
                            f"{type(cause).__name__}: {cause}")  # fmt: skip
            except RayActorError as e:  # Ray restarts it (max_restarts); a dead one fails fast
                self._retry(pending, item, attempts, label(item),
                            f"worker died ({type(e).__name__})")  # fmt: skip
                if isinstance(e, ActorUnavailableError):  # restarting: back once it answers
                    pings[actor.info.remote()] = (actor, time.monotonic() + RESTART_WAIT_S)
                    continue
            idle.append(actor)

    def _pinged(self, ref: Any, actor: Any, until: float, idle: deque[Any],
                pings: dict[Any, tuple[Any, float]]) -> None:  # fmt: skip
        """A restarting actor's ping came back: the actor is idle again if it answered, pinged
        again (after a pause) while it is unavailable and time is left, else left out."""
        from ray.exceptions import ActorUnavailableError, RayActorError

        try:
            self.ray.get(ref)
        except ActorUnavailableError:
            if time.monotonic() < until:
                time.sleep(RESTART_PAUSE_S)
                pings[actor.info.remote()] = (actor, until)
            else:
                log.warning("a Ray worker stayed unreachable for %.0f s; going on without it",
                            RESTART_WAIT_S)  # fmt: skip
            return
        except RayActorError:  # dead for good: tasks sent to it fail fast, as before
            pass
        idle.append(actor)

    @staticmethod
    def _retry(pending: deque[tuple[Any, int]], item: Any, attempts: int, name: str,
               why: str) -> None:  # fmt: skip
        log.warning("%s: %s; retrying", name, why)
        if attempts + 1 >= MAX_SHARD_ATTEMPTS:
            raise RenderFailed(f"{name} failed {attempts + 1} times (last: {why}); "
                               "rerunning resumes")  # fmt: skip
        pending.append((item, attempts + 1))

    def close(self) -> None:
        for a in self.actors:
            with contextlib.suppress(Exception):
                self.ray.get(a.close.remote(), timeout=60)
        self.ray.shutdown()
