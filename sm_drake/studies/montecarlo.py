"""``sm-drake montecarlo``: the scheme under the perturbations a real cell has, on Dask.

Each run is the scenario with its ``perturbation`` section replaced by
seeded random values: each body's mass and inertia in the controller's
dynamics model off by up to +/-20 % (independently), Gaussian sensor noise
on q and qdot, a joint-controller gain error, and, in half the runs, one
tick of sensor latency (none in the others). A run that fails in any other
way is reported as an error, with the others kept. Runs are independent
simulations submitted to a Dask distributed cluster: a local one using all
cores by default, or the scheduler at ``address`` (``tcp://host:8786``) to
scale out to many machines. The same seed gives the same study.
"""

from __future__ import annotations

import contextlib
import copy
import logging
import os
import re
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sm_drake.errors import SmDrakeError
from sm_drake.scenario import Scenario

MASS_ERROR = 0.20  # the controller's model: masses and inertias within +/-20 %
GAIN_ERROR = 0.20  # K_dj within +/-20 %
NOISE_Q_RAD = 1e-4  # standard deviation of the encoders' noise
NOISE_QDOT_RAD_S = 2e-3  # of the velocity estimate's noise


def SampleScenarios(base: Scenario, runs: int, seed: int) -> list[Scenario]:
    """``runs`` copies of ``base`` with seeded random perturbations."""
    from sm_drake.robot.plant import MakeRobotModel

    plant, robot = MakeRobotModel(base.robot)
    bodies = len(plant.GetBodyIndices(robot))
    rng = np.random.default_rng(seed)
    scenarios = []
    for i in range(runs):
        scenario = copy.deepcopy(base)
        p = scenario.perturbation
        p.mass_scales = (1 + rng.uniform(-MASS_ERROR, MASS_ERROR, bodies)).tolist()
        p.gain_error = float(rng.uniform(-GAIN_ERROR, GAIN_ERROR))
        p.sensor_noise_q = NOISE_Q_RAD
        p.sensor_noise_qdot = NOISE_QDOT_RAD_S
        p.latency_ticks = int(rng.integers(0, 2))
        p.seed = int(rng.integers(0, 2**31))
        scenario.name = f"{base.name}.mc{i}"
        scenarios.append(scenario)
    return scenarios


def RunOne(scenario: Scenario) -> dict:
    """One perturbed run, reduced to what the study reports (runs on a Dask worker)."""
    from sm_drake.run.metrics import RunMetrics
    from sm_drake.run.simulate import NonFiniteError, TrappedError, simulate

    p = scenario.perturbation
    row = {
        "name": scenario.name,
        "mass_scales": p.mass_scales,
        "gain_error": p.gain_error,
        "latency_ticks": p.latency_ticks,
        "outcome": "completed",
    }
    try:
        result = simulate(scenario)
    except TrappedError:
        return {**row, "outcome": "trapped"}
    except NonFiniteError:
        return {**row, "outcome": "non-finite"}
    except Exception as error:  # one run's failure, reported, not the study's end
        return {**row, "outcome": f"error: {type(error).__name__}: {' '.join(str(error).split())}"}
    metrics = RunMetrics.OfRun(result)
    row.update(
        outcome="completed" if result.completed else "incomplete",
        task_time=metrics.task_time,
        pca_violation=metrics.pca_violation,
        rrs_violation=metrics.rrs_violation,
        error_max=metrics.error_max,
        error_rms=metrics.error_rms,
        wall_time=result.wall_time,
    )
    return row


@dataclass
class Study:
    rows: list[dict]
    workers: int
    scheduler: str

    def format(self) -> str:
        done = [r for r in self.rows if r["outcome"] == "completed"]
        lines = [
            f"sm-drake montecarlo: {len(self.rows)} runs on {self.workers} Dask workers ({self.scheduler})",
            f"  completed {len(done)} of {len(self.rows)}"
            + "".join(
                f", {outcome} {sum(r['outcome'] == outcome for r in self.rows)}"
                for outcome in ("incomplete", "trapped", "non-finite")
                if any(r["outcome"] == outcome for r in self.rows)
            ),
        ]
        errors = [r for r in self.rows if r["outcome"].startswith("error")]
        if errors:
            lines.append(
                f"  failed {len(errors)}: " + "; ".join(f"{r['name']}: {r['outcome']}" for r in errors)
            )
        for key, unit, scale in (
            ("task_time", "s", 1),
            ("error_max", "mm", 1e3),
            ("error_rms", "mm", 1e3),
            ("pca_violation", "mm", 1e3),
            ("rrs_violation", "m, 1 or rad", 1),
        ):
            values = np.array([r[key] for r in self.rows if r.get(key) is not None], dtype=float) * scale
            if len(values):
                p5, p50, p95 = np.percentile(values, [5, 50, 95])
                lines.append(
                    f"  {key:<14} median {p50:9.4g}  5-95 % [{p5:.4g}, {p95:.4g}]  "
                    f"max {values.max():.4g} {unit}"
                )
        return "\n".join(lines)


MAX_RUNS = 100_000  # runs in one study
MAX_WORKERS = 256  # local workers
CONNECT_TIMEOUT_S = 20.0  # to reach a scheduler
WORKERS_TIMEOUT_S = 60.0  # for a scheduler to have a worker
CLOSE_TIMEOUT_S = 10.0  # for the cluster to close; then its local workers are killed
POLL_S = 0.25  # how often a running study checks for a stop (Ctrl-C, SIGTERM)
SCHEDULER_ADDRESS = re.compile(r"(tcp|tls|ws|wss|ucx|inproc)://\S+")


class ClusterError(SmDrakeError, RuntimeError):
    """The study's arguments or its cluster: no scheduler reached, no worker in time."""


def CheckStudy(runs: int, seed: int, address: str | None, workers: int | None) -> None:
    """The study's own arguments, before any cluster starts; raises ClusterError in one line."""
    if not 1 <= runs <= MAX_RUNS:
        raise ClusterError(f"--runs {runs}: expected 1 to {MAX_RUNS:,}")
    if seed < 0:
        raise ClusterError(f"--seed {seed}: expected a whole number >= 0")
    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise ClusterError(f"--workers {workers}: expected 1 to {MAX_WORKERS}")
    if address is not None and not SCHEDULER_ADDRESS.fullmatch(address):
        raise ClusterError(f"--scheduler {address}: expected a Dask address such as tcp://host:8786")


def RunStudy(
    base: Scenario,
    runs: int,
    seed: int = 0,
    address: str | None = None,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    poll: Callable[[], None] | None = None,
    run: Callable[[Scenario], dict] = RunOne,
) -> Study:
    """Runs the study on a Dask cluster: the scheduler at ``address``, or a local one.

    ``progress(done, runs)`` is called once the cluster is up (``done`` 0) and
    as runs finish, ``poll()`` every :data:`POLL_S` while they run (either may raise to stop the study: the
    cluster is closed and its workers with it). Every wait is bounded:
    reaching the scheduler (:data:`CONNECT_TIMEOUT_S`) and its first worker
    (:data:`WORKERS_TIMEOUT_S`). A local cluster's workers ignore Ctrl-C (the
    terminal sends it to them too): this process stops them. A run whose
    task fails on the cluster (its worker died on every try: Dask's
    ``KilledWorker``) is a row of its own, an error, and the other runs are
    kept. ``run``: what each run is (default :func:`RunOne`).

    Raises:
        ClusterError: bad arguments (:func:`CheckStudy`), no scheduler, no worker.
    """
    from dask.distributed import Client, LocalCluster

    CheckStudy(runs, seed, address, workers)
    cluster = client = None
    local_workers: list[int] = []
    # Dask's own notes and errors (a cancelled task, a worker closing, a heartbeat to a scheduler closed
    # under load) would interleave with the study's lines: each run's failure is in its row instead.
    previous_level = logging.getLogger("distributed").level
    logging.getLogger("distributed").setLevel(logging.CRITICAL)
    try:
        if address is None:
            n = workers or os.cpu_count() or 1
            # The worker processes inherit both: they read their logging levels from the environment.
            with _IgnoringInterrupts(), _Environment(DASK_LOGGING__DISTRIBUTED="critical"):
                cluster = LocalCluster(
                    n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None
                )
            client, scheduler = Client(cluster), "local cluster"
        else:
            client, scheduler = _Connect(Client, address, poll), address
        try:
            client.wait_for_workers(1, timeout=WORKERS_TIMEOUT_S)
        except TimeoutError:
            raise ClusterError(
                f"the scheduler at {scheduler} has no worker after {WORKERS_TIMEOUT_S:g} s"
            ) from None
        count = len(client.scheduler_info()["workers"])
        if progress is not None:  # the cluster is up: the runs begin
            progress(0, runs)
        if cluster is not None:  # this process started them: it ends them, whatever happens
            local_workers = list(client.run(os.getpid).values())
        scenarios = SampleScenarios(base, runs, seed)
        futures = client.map(run, scenarios, pure=False)
        pending, done = set(futures), 0
        while pending:
            finished = {future for future in pending if future.done()}
            pending -= finished
            for _ in finished:
                done += 1
                if progress is not None:
                    progress(done, runs)
            if poll is not None:
                poll()
            if pending and not finished:
                time.sleep(POLL_S)
        rows = [_Row(future, scenario) for future, scenario in zip(futures, scenarios, strict=True)]
    finally:  # no worker processes left behind, whatever failed, in bounded time
        try:
            with contextlib.suppress(Exception):  # the study's own error, if any, is the one to tell
                if client is not None:
                    client.close(timeout=CLOSE_TIMEOUT_S)
                if cluster is not None:
                    cluster.close(timeout=CLOSE_TIMEOUT_S)
        finally:
            for pid in local_workers:  # a worker still busy in a run after the close: ended here
                if _ChildOfThis(pid):
                    with contextlib.suppress(OSError):
                        os.kill(pid, signal.SIGKILL)
            logging.getLogger("distributed").setLevel(previous_level)
    return Study(rows=list(rows), workers=count, scheduler=scheduler)


def _Connect(Client, address: str, poll: Callable[[], None] | None):
    """The client of the scheduler at ``address``, within :data:`CONNECT_TIMEOUT_S` whatever answers.

    Dask bounds the connection, not the handshake after it: a server that
    accepts and never answers (a plain HTTP server) would hold the client
    for ever, and one that answers something else can make it read a length
    of exabytes. So the handshake is tried first on a connection of its own,
    in an event loop of this call's, bounded and cancelled at the bound,
    ``poll()`` (a stop) called as it waits; only a scheduler that answered
    it is given to ``Client``.

    Raises:
        ClusterError: no scheduler answered as one in time.
    """
    import asyncio

    from distributed.comm import connect

    async def handshake():
        comm = await connect(address, timeout=CONNECT_TIMEOUT_S)
        comm.abort()

    async def bounded():
        task = asyncio.ensure_future(handshake())
        deadline = time.monotonic() + CONNECT_TIMEOUT_S
        try:
            while not task.done():
                await asyncio.wait({task}, timeout=POLL_S)
                if poll is not None:
                    poll()
                if not task.done() and time.monotonic() > deadline:
                    raise TimeoutError(f"no answer in {CONNECT_TIMEOUT_S:g} s")
            task.result()
        finally:
            task.cancel()

    try:
        asyncio.run(bounded())
        return Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, MemoryError, ValueError, TypeError) as error:  # nothing Dask-like there
        why = str(error) if isinstance(error, TimeoutError) and str(error) else error.__class__.__name__
        raise ClusterError(f"no Dask scheduler at {address} ({why})") from None


def _ChildOfThis(pid: int) -> bool:
    """Whether process ``pid`` is still a child of this process (not a number reused since)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return int(f.read().rsplit(")", 1)[1].split()[1]) == os.getpid()
    except (OSError, ValueError, IndexError):
        return False


def _Row(future, scenario: Scenario) -> dict:
    """The row of a finished run: its own, or an error row when its task failed on the cluster."""
    if future.status == "finished":
        return future.result()
    error = future.exception()
    what = " ".join(str(error).split())
    if type(error).__name__ == "KilledWorker":
        what = "its worker died on every try (Dask's KilledWorker)"
    p = scenario.perturbation
    return {
        "name": scenario.name,
        "mass_scales": p.mass_scales,
        "gain_error": p.gain_error,
        "latency_ticks": p.latency_ticks,
        "outcome": f"error: {type(error).__name__}: {what}",
    }


class _Environment:
    """Environment variables set within the block, restored after it."""

    def __init__(self, **values: str):
        self._values = values

    def __enter__(self):
        self._previous = {name: os.environ.get(name) for name in self._values}
        os.environ.update(self._values)
        return self

    def __exit__(self, *exc):
        for name, value in self._previous.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
        return False


class _IgnoringInterrupts:
    """SIGINT ignored within the block (in the main thread; elsewhere nothing changes)."""

    def __enter__(self):
        self._previous = None
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
        return self

    def __exit__(self, *exc):
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
        return False
