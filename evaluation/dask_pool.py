"""jde-eval on a Dask cluster (``--dask ADDRESS``, or ``--dask local`` for a LocalCluster of
``--workers`` processes): one task per scenario; each Dask worker process runs its own
private stack (started at its first task, stopped when the worker closes) and returns the
record, with the run's figure when asked. The map files travel with the task, so workers on
other machines need the package installed and nothing else.
"""

from __future__ import annotations

import hashlib
import logging
import tempfile
import threading
import uuid
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from distributed import Client, LocalCluster, WorkerPlugin, as_completed, get_worker

from evaluation.outcome import EXIT_OK, EXIT_STACK, ProgressBar, StackFailed
from evaluation.private_stack import OnRecord, PrivateStack, StackPlan
from maps.loader import read_yaml
from simulator.scenario import Scenario, ScenarioError

PLUGIN = "jde-eval-stack"
log = logging.getLogger("jde.eval")


@dataclass(frozen=True)
class MapFiles:
    """A map_server map as bytes: its YAML and the image it names."""

    yaml_name: str
    yaml: bytes
    image_name: str
    image: bytes

    @classmethod
    def read(cls, yaml_path: str) -> MapFiles:
        path = Path(yaml_path)
        image = str(read_yaml(path, ScenarioError).get("image", ""))
        return cls(path.name, path.read_bytes(), image, (path.parent / image).read_bytes())

    def write(self, root: Path) -> str:
        """Into ``root/<content hash>/`` (once); the YAML's path there."""
        digest = hashlib.sha256(self.yaml + self.image).hexdigest()[:16]
        folder = root / digest
        target = folder / self.yaml_name
        if not target.exists():
            (folder / self.image_name).parent.mkdir(parents=True, exist_ok=True)
            (folder / self.image_name).write_bytes(self.image)
            target.write_bytes(self.yaml)
        return str(target)


@dataclass(frozen=True)
class Job:
    index: int
    scenario: Scenario
    map_files: MapFiles
    figure: bool


class StackPlugin(WorkerPlugin):
    """A private stack per Dask worker, started lazily, stopped at the worker's close."""

    name = PLUGIN

    def __init__(self, plan: StackPlan) -> None:
        self.plan = plan

    def setup(self, worker: Any) -> None:
        self.lock = threading.Lock()  # one scenario at a time on this worker's stack
        self.stop = threading.Event()
        self.scratch = tempfile.TemporaryDirectory(prefix="jde-eval-dask-")
        self.root = Path(self.scratch.name)
        self.stack: PrivateStack | None = None
        self.robot = f"{self.plan.robot}{uuid.uuid4().hex[:8]}"

    def teardown(self, worker: Any) -> None:
        self.stop.set()
        with self.lock:
            if self.stack is not None:
                self.stack.__exit__(None, None, None)
                self.stack = None
        self.scratch.cleanup()

    def evaluate(self, job: Job) -> tuple[dict[str, Any], bytes | None]:
        with self.lock:
            scenario = replace(job.scenario, map_path=job.map_files.write(self.root / "maps"))
            if self.stack is None:
                figures = self.root / "figures"
                figures.mkdir(exist_ok=True)
                self.stack = PrivateStack(self.plan, self.robot, self.root, scenario.map_path,
                                          self.stop, figures).__enter__()
            try:
                record = self.stack.evaluate(scenario, job.index)
            except StackFailed:
                self.stack.__exit__(None, None, None)  # the next task starts a new one
                self.stack = None
                raise
            figure = self.root / "figures" / f"{scenario.name}.png"
            png = figure.read_bytes() if job.figure and figure.exists() else None
            return record, png


def evaluate_on_worker(job: Job) -> tuple[dict[str, Any], bytes | None]:
    """The Dask task: this worker's stack runs the scenario."""
    plugin: StackPlugin = get_worker().plugins[PLUGIN]
    return plugin.evaluate(job)


def run(address: str, plan: StackPlan, scenarios: list[Scenario], workers: int,
        on_record: OnRecord, bar: ProgressBar, png_dir: Path | None = None) -> int:
    """Every scenario as a task of the cluster at ``address`` ("local": a LocalCluster of
    ``workers`` single-threaded processes); EXIT_OK, or EXIT_STACK when a task failed."""
    cluster = (LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                            dashboard_address=None) if address == "local" else None)
    maps = {path: MapFiles.read(path) for path in {s.map_path for s in scenarios}}
    failures = 0
    try:
        with Client(cluster if cluster is not None else address) as dask:
            dask.register_plugin(StackPlugin(plan), name=PLUGIN)
            token = uuid.uuid4().hex[:8]
            futures = {dask.submit(evaluate_on_worker,
                                   Job(index, scenario, maps[scenario.map_path],
                                       png_dir is not None),
                                   key=f"jde-eval-{token}-{index}", retries=1): index
                       for index, scenario in enumerate(scenarios)}
            for future in as_completed(futures):
                index = futures[future]
                try:
                    record, png = future.result()
                except Exception as error:  # a task's failure is reported, the rest go on
                    failures += 1
                    log.error("scenario %s failed on its Dask worker: %s",
                              scenarios[index].name, error)
                    continue
                on_record(index, record)
                bar.finished(record)
                if png is not None and png_dir is not None:
                    (png_dir / f"{scenarios[index].name}.png").write_bytes(png)
    finally:
        if cluster is not None:
            cluster.close()
    return EXIT_STACK if failures else EXIT_OK


