"""Engines: run a list of RunSpecs, stream each result to disk as it finishes, resume.

    results, elapsed = run_specs(specs, out_dir, Engine("ray", jobs=2), backend="inprocess")

Two engines, the same results (lockstep and in-process runs are deterministic):

* ``local`` (the default): in-process runs in a process pool of ``jobs`` workers; node runs in a
  thread pool of ``jobs`` threads, each run a ``puma_launch`` process on a ROS_DOMAIN_ID taken
  from a pool of ``jobs`` domains (``domain_base`` on) and given back when it ends, so two
  concurrent runs never share a domain.
* ``ray``: each run one Ray task (one CPU). Without an address a local Ray is started with
  ``jobs`` CPUs (and shut down at the end); with one (``--address HOST:PORT`` or ``auto``) the
  runs go to that cluster, whose nodes must have this package installed. The driver keeps at
  most ``jobs`` tasks in flight and hands each a free domain of the same pool, so node runs on
  one machine never share a domain (with loopback-only discovery, runs on different machines
  cannot meet anyway).

``run_specs`` appends each finished run to OUT/results.jsonl (tools.results_log) and shows the
progress over all runs with an ETA: a tqdm bar on a terminal, one plain line per run otherwise
(CI logs, files). With ``resume`` the runs the file already holds are not run again.
"""
import os
import signal
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, ThreadPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass

from puma_force_control.tools.results_log import ResultsLog, run_key

ENGINES = ("local", "ray")
RAY_WORKER_NICENESS = "RAY_worker_niceness"   # Ray's setting (ray_constants): its workers' nice
RAY_OBJECT_STORE_BYTES = 256 * 1024 ** 2   # results are small: a run's series is ~0.2 MB


@dataclass
class Engine:
    kind: str = "local"
    jobs: int = 1
    domain_base: int = 102
    address: str = None           # ray: an existing cluster's address; None: start a local Ray


def add_arguments(parser):
    """--engine, --address, --resume on puma_experiment's parser."""
    parser.add_argument("--engine", choices=ENGINES, default="local",
                        help="local: a process pool (in-process runs) or thread pool (node runs) "
                             "on this machine (default); ray: one Ray task per run")
    parser.add_argument("--address", default=None,
                        help="--engine ray: the address of an existing Ray cluster (e.g. "
                             "HOST:6379 or auto); without it a local Ray is started")
    parser.add_argument("--resume", action="store_true",
                        help="skip the runs OUTPUT/results.jsonl already holds (a killed sweep "
                             "or campaign goes on where it stopped)")


def run_one(spec, backend, domain=None, from_bags=False):
    """One spec on this worker: a RunResult, never an exception."""
    from puma_force_control.tools import experiment
    start = time.monotonic()
    try:
        if from_bags:
            return experiment.analyze(spec)
        if backend == "inprocess":
            return experiment.execute_inprocess(spec)
        return experiment.execute(spec, domain, compose=backend == "composed")
    except Exception as exc:  # reported as the run's failure, the others go on
        return experiment.RunResult(spec, 1, time.monotonic() - start,
                                    error=f"{type(exc).__name__}: {exc}")


def _bounded(submit, wait_any, specs, slots):
    """Submit ``specs`` with at most len(slots) in flight, each holding one slot (a ROS domain)
    until it finishes; yields results as they finish. ``submit(spec, slot) -> handle``,
    ``wait_any(handles) -> [(handle, result), ...]`` (at least one)."""
    free, pending, todo = list(slots), {}, list(specs)
    while todo or pending:
        while todo and free:
            slot = free.pop(0)
            pending[submit(todo.pop(0), slot)] = slot
        for handle, result in wait_any(list(pending)):
            free.append(pending.pop(handle))
            yield result


def run_local(specs, engine: Engine, backend, from_bags=False):
    inprocess = backend == "inprocess" and not from_bags
    executor = (ProcessPoolExecutor if inprocess else ThreadPoolExecutor)(max_workers=engine.jobs)

    def wait_any(futures):
        done, _ = wait(futures, return_when=FIRST_COMPLETED)
        return [(f, f.result()) for f in done]

    finished = False
    try:
        yield from _bounded(lambda spec, domain: executor.submit(run_one, spec, backend, domain,
                                                                 from_bags),
                            wait_any, specs, range(engine.domain_base,
                                                   engine.domain_base + engine.jobs))
        finished = True
    finally:
        if not finished:   # interrupted (Ctrl-C, SIGTERM) or abandoned: no run may go on
            stop_workers(executor)
        executor.shutdown(wait=True, cancel_futures=True)


STOP_GRACE = 5.0   # s: an interrupted campaign's workers get this long before SIGKILL


def stop_workers(executor):
    """Stop the runs in flight of an interrupted campaign: the queued ones cancelled, a process
    pool's workers (in-process runs) terminated, a thread pool's node runs' launchers sent SIGINT
    (they stop their nodes); whatever is left after STOP_GRACE is killed. What finished is in
    results.jsonl already (--resume)."""
    from puma_force_control.tools.experiment import stop_launchers
    executor.shutdown(wait=False, cancel_futures=True)
    processes = list((getattr(executor, "_processes", None) or {}).values())
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    stop_launchers()
    deadline = time.monotonic() + STOP_GRACE
    for proc in processes:
        proc.join(max(0.0, deadline - time.monotonic()))
        if proc.is_alive():
            proc.kill()
    stop_launchers(kill=time.monotonic() >= deadline)


@contextmanager
def sigterm_as_interrupt():
    """SIGTERM raises KeyboardInterrupt in the main thread, as Ctrl-C does, so a terminated
    campaign stops its workers and keeps what finished (its default would kill this process
    alone and leave the pool's workers running). Elsewhere than the main thread: nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def ray_init(engine: Engine) -> bool:
    """Start a local Ray (or connect to ``engine.address``) unless one is up; True if this call
    started or connected it (so it shuts it down)."""
    import ray
    if ray.is_initialized():
        return False
    if engine.address:
        ray.init(address=engine.address, log_to_driver=False)
    else:
        init_local_ray(engine.jobs)
    return True


RAY_STARTUP_TRIES = 2


def init_local_ray(cpus: int):
    """ray.init of a local Ray with ``cpus`` CPUs. Ray waits a fixed 30 s for its own raylet to
    register ("The current node timed out during startup"), which a loaded machine can miss:
    then it is shut down and started once more, saying so on stderr."""
    import ray
    # Ray runs its workers at niceness 15 unless told: node runs started from them inherit it
    # and lose the cores to every other process (Ray's own included); the local engine's runs
    # get the user's priority, and so do these (a cluster's: its `ray start`'s environment)
    os.environ.setdefault(RAY_WORKER_NICENESS, "0")
    for attempt in range(1, RAY_STARTUP_TRIES + 1):
        try:
            return ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False,
                            object_store_memory=RAY_OBJECT_STORE_BYTES)
        except Exception as exc:   # Ray raises a bare Exception for this
            if "timed out during startup" not in str(exc) or attempt == RAY_STARTUP_TRIES:
                raise
            print(f"Ray's start-up timed out (a busy machine?): {exc}; starting it once more",
                  file=sys.stderr, flush=True)
            ray.shutdown()


def ray_jobs(default: int) -> int:
    """The CPUs of the Ray cluster this driver is connected to (one task per CPU)."""
    import ray
    return int(ray.cluster_resources().get("CPU", default)) or default


def run_on_ray_node(spec, backend, domain=None, from_bags=False):
    """``run_one`` as a Ray task: the result names the Ray node that ran it
    (details["ray_node"], its node id), so a campaign on a cluster says where its runs went."""
    import ray
    result = run_one(spec, backend, domain, from_bags)
    result.details = {**(result.details or {}),
                      "ray_node": ray.get_runtime_context().get_node_id(),
                      "ray_worker_niceness": os.nice(0)}
    return result


def ray_node_summary(results) -> str:
    """'runs per Ray node: <id8> (<address>): N, ...' of results that name their node."""
    import ray
    address = {n["NodeID"]: n.get("NodeManagerAddress", "?") for n in ray.nodes()}
    counts = {}
    for result in results:
        node = (result.details or {}).get("ray_node")
        if node:
            counts[node] = counts.get(node, 0) + 1
    nice = max((int((r.details or {}).get("ray_worker_niceness", 0)) for r in results),
               default=0)
    return "runs per Ray node: " + ", ".join(
        f"{node[:8]} ({address.get(node, '?')}): {n}" for node, n in sorted(counts.items())) + (
        f"; the Ray workers ran at niceness {nice}: node runs compete at that priority "
        f"(export {RAY_WORKER_NICENESS}=0 before `ray start`)" if nice > 0 else "")


def run_ray(specs, engine: Engine, backend, from_bags=False):
    import ray
    started = ray_init(engine)
    task = ray.remote(num_cpus=1, max_retries=0)(run_on_ray_node)
    pending, finished = [], []

    def submit(spec, domain):
        ref = task.remote(spec, backend, domain, from_bags)
        pending.append(ref)
        return ref

    def wait_any(refs):
        ready, _ = ray.wait(refs, num_returns=1)
        for ref in ready:
            pending.remove(ref)
        done = [(ref, ray.get(ref)) for ref in ready]
        finished.extend(result for _, result in done)
        return done

    try:
        yield from _bounded(submit, wait_any, specs,
                            range(engine.domain_base, engine.domain_base + engine.jobs))
        if finished:
            print(ray_node_summary(finished), flush=True)
    finally:
        for ref in pending:   # interrupted: the runs still in flight are of no use
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()


RUNNERS = {"local": run_local, "ray": run_ray}


class Progress:
    """Progress over all runs with an ETA: a tqdm bar on a terminal, else one line per run."""

    def __init__(self, total: int, resumed: int = 0, stream=None):
        self.total, self.done, self.resumed = total, 0, resumed
        self.stream = stream or sys.stdout
        self.started = time.monotonic()
        self.bar = None
        if resumed:
            print(f"resuming: {resumed} run(s) already in results.jsonl, {total} to run",
                  file=self.stream, flush=True)
        if total and getattr(self.stream, "isatty", lambda: False)():
            from tqdm import tqdm
            self.bar = tqdm(total=total, file=self.stream, unit="run", smoothing=0.1)

    def eta(self) -> float:
        elapsed = time.monotonic() - self.started
        return elapsed / self.done * (self.total - self.done) if self.done else float("nan")

    def update(self, result, note=""):
        self.done += 1
        status = result.error or note or "ok"
        if self.bar is not None:
            self.bar.set_postfix_str(f"{result.spec.label}: {status}"[:60], refresh=False)
            self.bar.update(1)
            if result.error:
                self.bar.write(f"{result.spec.group} / {result.spec.label}: {result.error}")
            return
        print(f"[{self.done:>3}/{self.total}] {result.spec.group} / {result.spec.label}: "
              f"{result.wall_time:.1f} s, {status} (ETA {self.eta():.0f} s)",
              file=self.stream, flush=True)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def run_specs(specs, out_dir, engine: Engine, backend="nodes", from_bags=False, resume=False,
              annotate=None, save_series=True, keep_series=True, make_result=None):
    """Run ``specs`` (distinct keys) on ``engine``; every result is appended to
    OUT/results.jsonl as it finishes. ``resume``: the specs whose key the file holds are restored
    from it (metrics, details, saved series), not run. ``annotate(result) -> dict`` adds details
    to a fresh result before it is written (a map cell's class); ``keep_series=False`` drops the
    series once written. Returns (results in the order of ``specs``, seconds)."""
    if make_result is None:
        from puma_force_control.tools.experiment import RunResult as make_result
    log = None if from_bags else ResultsLog(out_dir, save_series=save_series)
    records = log.start(resume) if log else {}
    for number, label, problem in (log.unfit if log else ()):
        print(f"resume: {log.path} line {number}{f' ({label})' if label else ''} does not fit "
              f"({problem}): that run runs again", file=sys.stderr, flush=True)
    results, todo = {}, []
    for spec in specs:
        record = records.get(run_key(spec))
        if record is not None:
            result = log.restore(spec, record, make_result,
                                 labels=_labels(spec) if record.get("series") else None)
            result.details["resumed"] = True
            results[spec.key] = result
        else:
            todo.append(spec)
    started = time.monotonic()
    progress = Progress(len(todo), len(specs) - len(todo))
    try:
        with sigterm_as_interrupt():
            runs = RUNNERS[engine.kind](todo, engine, backend, from_bags) if todo else iter(())
            try:
                for result in runs:
                    note = ""
                    if annotate is not None:
                        result.details = {**(getattr(result, "details", None) or {}),
                                          **annotate(result)}
                        note = result.details.get("class", "")
                    if log:
                        log.append(result, backend)
                    if not keep_series:
                        result.series = None
                    results[result.spec.key] = result
                    progress.update(result, note)
            finally:
                if hasattr(runs, "close"):
                    runs.close()   # an interrupted runner stops its workers (run_local)
    except KeyboardInterrupt:
        if log:
            print(f"\ninterrupted: {len(results)} of {len(specs)} run(s) in {log.path}; the same "
                  "command with --resume goes on from there", file=sys.stderr, flush=True)
        raise
    finally:
        progress.close()
    return [results[spec.key] for spec in specs], time.monotonic() - started


def _labels(spec) -> dict:
    from puma_force_control.tools.experiment import _labels as labels
    return labels(spec)
