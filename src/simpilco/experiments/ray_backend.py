"""Runs as Ray tasks on a Ray cluster, in place of the local process pool.

``simpilco benchmark --ray ADDRESS`` connects to a running cluster
(``ray start --head`` on one node, ``ray start --address HEAD:6379`` on the
others; ``auto`` finds the local one) and submits every run as one task of
``--ray-cpus`` CPUs. The run directories live under ``--out``, which every
node must see at the same path (shared storage: NFS, a cluster file
system); :func:`check_shared_out` asks each node before anything runs.

A task whose worker process or node dies is retried by Ray (at most
:data:`RAY_RETRIES` times); the retry resumes the run from its run
directory, so a lost node costs at most the iteration it was in. A task
whose run shows no progress for the stall limit is cancelled and
submitted again, as the local pool kills and restarts its worker.
"""

from __future__ import annotations

import socket
import uuid
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

from simpilco.errors import ConfigError
from simpilco.experiments.progress import Progress
from simpilco.experiments.settings import RunSpec
from simpilco.experiments.supervision import stalled_runs
from simpilco.experiments.worker import RunOutcome, execute
from simpilco.interrupts import raise_if_stopping

__all__ = ["RAY_RETRIES", "check_shared_out", "connect", "run_on_ray"]

RAY_RETRIES = 2
"""How often Ray runs a task again whose worker or node died (``max_retries``),
and how often a stalled run is cancelled and submitted again."""

_PROBE = ".ray-shared-storage-check"


def _ray() -> ModuleType:
    try:
        import ray
    except ImportError:
        raise ConfigError(
            "--ray needs Ray, which is not installed: pip install 'simpilco[ray]'"
        ) from None
    return ray


def connect(address: str) -> ModuleType:
    """Ray, connected to the cluster at ``address`` (``auto``: the local one); a process
    already connected (a test's ``ray.init``) stays on its cluster."""
    ray = _ray()
    if not ray.is_initialized():
        try:
            ray.init(address=address, log_to_driver=False, include_dashboard=False)
        except ConnectionError as exc:
            raise ConfigError(
                f"--ray {address}: no Ray cluster there ({exc}); start one with "
                f"`ray start --head` or give its address"
            ) from None
    return ray


def _read_probe(path: str) -> tuple[str, str]:
    """``(host, content of path)`` as a node sees it (``""`` where it cannot read it)."""
    try:
        return socket.gethostname(), Path(path).read_text()
    except OSError:
        return socket.gethostname(), ""


def check_shared_out(ray: ModuleType, out: Path) -> None:
    """Every alive node of the cluster reads the file this process wrote under ``out``,
    else a :class:`ConfigError` naming the nodes that cannot."""
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    out.mkdir(parents=True, exist_ok=True)
    probe = out.resolve() / _PROBE
    token = uuid.uuid4().hex
    probe.write_text(token)
    read = ray.remote(num_cpus=0)(_read_probe)
    try:
        nodes = [n for n in ray.nodes() if n.get("Alive")]
        refs = [
            read.options(
                scheduling_strategy=NodeAffinitySchedulingStrategy(n["NodeID"], soft=False)
            ).remote(str(probe))
            for n in nodes
        ]
        seen = ray.get(refs)
    finally:
        probe.unlink(missing_ok=True)
    blind = [
        f"{node.get('NodeManagerAddress', '?')} ({host})"
        for node, (host, content) in zip(nodes, seen, strict=True)
        if content != token
    ]
    if blind:
        raise ConfigError(
            f"--out {out} is not visible at {probe.parent} on the Ray node(s) "
            f"{', '.join(blind)}: put it on storage every node mounts at the same path"
        )


def run_on_ray(
    todo: list[RunSpec],
    out: Path,
    address: str,
    cpus: float,
    outcomes: dict[str, RunOutcome],
    progress: Progress,
    echo: Callable[[str], None],
    poll_seconds: float,
    stall_seconds: float,
) -> None:
    """Run ``todo`` (run directories under ``out``) as Ray tasks of ``cpus`` CPUs each on
    the cluster at ``address``."""
    ray = connect(address)
    check_shared_out(ray, out)
    task = ray.remote(num_cpus=cpus, max_retries=RAY_RETRIES)(execute)
    pending = {task.remote(spec): spec for spec in todo}
    restarts = {spec.path: 0 for spec in todo}
    echo(f"{progress.stamp()} {len(todo)} run(s) submitted to the Ray cluster at {address}")
    try:
        while pending:
            raise_if_stopping()  # a Ctrl-C whose exception Python dropped
            done, _ = ray.wait(list(pending), num_returns=1, timeout=poll_seconds)
            for ref in done:
                spec = pending.pop(ref)
                try:
                    outcome = ray.get(ref)
                except ray.exceptions.RayError as exc:
                    reason = str(exc).strip().splitlines()[0] if str(exc).strip() else repr(exc)
                    message = f"its Ray task failed after {RAY_RETRIES} retries: {reason}"
                    outcome = RunOutcome(spec, "error", None, 0.0, message)
                outcomes[spec.path] = outcome
                progress.finished(outcome)
            progress.poll(pending.values())
            late = {
                s.path
                for s, _, _ in stalled_runs(pending.values(), progress.session, stall_seconds)
            }
            for ref in [r for r, s in pending.items() if s.path in late]:
                spec = pending.pop(ref)
                ray.cancel(ref, force=True)
                if restarts[spec.path] >= RAY_RETRIES:
                    outcome = RunOutcome(spec, "error", None, 0.0, "stalled on every retry")
                    outcomes[spec.path] = outcome
                    progress.finished(outcome)
                    continue
                restarts[spec.path] += 1
                echo(f"{progress.stamp()} {spec.label}: no progress, its task submitted again")
                pending[task.remote(spec)] = spec
    except KeyboardInterrupt:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
