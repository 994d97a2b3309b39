"""Running a batch on a Dask distributed cluster (the optional ``[dask]`` extra).

The FMU travels to the workers as bytes inside a worker plugin, registered once per batch: each
worker writes it once into its local directory and opens one session per worker thread from
there (run Dask workers with ``--nthreads 1``: the plant is Python and holds the GIL). Workers
need the dualarm package installed, not a shared file system: a worker writes each run into its
local directory and sends the run directory back as a tar archive, which the client installs.
"""

from __future__ import annotations

import contextlib
import hashlib
import shutil
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

from distributed import Client, WorkerPlugin, as_completed, get_worker

from dualarm.batch.executors import Outcome, Session, SessionFactory, Task, execute
from dualarm.batch.store import pack_dir

PLUGIN_PREFIX = "dualarm-fmu-"
CONNECT_SECONDS = 5.0   # s, to reach the scheduler: a wrong address is an error in seconds, not 30 s


class FMUPlugin(WorkerPlugin):
    """Carries the FMU's bytes to every worker; holds one session per worker thread.

    Parameters
    ----------
    factory : opens a session from the FMU path on the worker
    fmu_bytes : the FMU file's contents
    """

    def __init__(self, factory: SessionFactory, fmu_bytes: bytes) -> None:
        self.factory = factory
        self.fmu_bytes = fmu_bytes
        self.sha256 = hashlib.sha256(fmu_bytes).hexdigest()
        self.name = PLUGIN_PREFIX + self.sha256[:16]

    def setup(self, worker) -> None:
        """Write the FMU once into the worker's local directory."""
        self.workdir = Path(tempfile.mkdtemp(prefix="dualarm-", dir=worker.local_directory))
        self.fmu_path = self.workdir / "DualArmPlant.fmu"
        self.fmu_path.write_bytes(self.fmu_bytes)
        self._local = threading.local()
        self._sessions: list[Session] = []
        self._lock = threading.Lock()

    def session(self) -> Session:
        """This thread's session, opened on first use."""
        if getattr(self._local, "session", None) is None:
            self._local.session = self.factory(self.fmu_path)
            with self._lock:
                self._sessions.append(self._local.session)
        return self._local.session

    def teardown(self, worker) -> None:
        """Close every session and remove the FMU copy."""
        for session in self._sessions:
            session.close()
        shutil.rmtree(self.workdir, ignore_errors=True)


def _run_on_worker(plugin_name: str, task: Task) -> Outcome:
    """A Dask task: run into a worker-local directory and return the outcome with the directory packed."""
    plugin: FMUPlugin = get_worker().plugins[plugin_name]
    with tempfile.TemporaryDirectory(prefix=f"{task.run_id}-", dir=plugin.workdir) as tmp:
        run_dir = Path(tmp) / task.run_id
        outcome = execute(plugin.session(), task, run_dir)
        archive = pack_dir(run_dir) if run_dir.is_dir() else None
    return Outcome(outcome.run_id, outcome.status, outcome.errors, outcome.elapsed_s, outcome.worker, archive)


class SchedulerUnreachable(OSError):
    """The Dask scheduler could not be reached within :data:`CONNECT_SECONDS` (or the address is malformed)."""


@dataclass
class DaskExecutor:
    """Runs tasks on a Dask cluster.

    Parameters
    ----------
    factory : opens a worker's session from the FMU path (``FMUSession`` for real runs)
    fmu_path : the FMU file on this machine
    scheduler : the scheduler's address (``tcp://host:8786``)
    connect_s : how long to try to reach the scheduler, s
    """

    factory: SessionFactory
    fmu_path: Path
    scheduler: str
    connect_s: float = CONNECT_SECONDS
    workers_used: set[str] = field(default_factory=set)
    _client: Client | None = field(default=None, init=False, repr=False)

    def connect(self) -> None:
        """Open the client now (``run`` does it otherwise).

        Raises
        ------
        SchedulerUnreachable
            Naming the address and the cause, after at most ``connect_s`` seconds.
        """
        if self._client is not None:
            return
        try:
            self._client = Client(self.scheduler, timeout=self.connect_s)
        except (OSError, ValueError, TypeError) as exc:   # TimeoutError is an OSError
            raise SchedulerUnreachable(f"cannot reach the Dask scheduler at {self.scheduler!r} within "
                                       f"{self.connect_s:g} s: {exc}") from None

    def shutdown(self) -> None:
        """Close the client (the cluster goes on)."""
        if self._client is not None:
            self._client.close()
            self._client = None

    def run(self, tasks: Iterable[Task], on_outcome: Callable[[Outcome], None]) -> None:
        """Run every task on the cluster; a task whose worker died (Dask's KilledWorker) is an error outcome."""
        tasks = list(tasks)
        if not tasks:
            return
        self.connect()
        try:
            self._run(self._client, tasks, on_outcome)
        finally:
            self.shutdown()

    def _run(self, client: Client, tasks: list[Task], on_outcome: Callable[[Outcome], None]) -> None:
        """Register the FMU plugin, submit every task, report outcomes as they complete."""
        plugin = FMUPlugin(self.factory, Path(self.fmu_path).read_bytes())
        client.register_plugin(plugin, name=plugin.name)
        futures = {client.submit(_run_on_worker, plugin.name, task, key=f"dualarm-run-{task.run_id}", pure=False):
                   task for task in tasks}
        try:
            for future in as_completed(futures):
                task = futures[future]
                try:
                    outcome = future.result()
                except Exception as exc:  # KilledWorker, a lost connection: the run is an error, the batch goes on
                    outcome = Outcome(task.run_id, "error", [f"dask: {type(exc).__name__}: {exc}"])
                self.workers_used.add(outcome.worker)
                on_outcome(outcome)
        finally:
            client.cancel(list(futures))
            with contextlib.suppress(Exception):  # a lost scheduler must not hide the first error
                client.unregister_worker_plugin(plugin.name)
