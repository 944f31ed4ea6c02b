"""Where chunks run: this machine's cores (`local`) or a Ray cluster (`ray`).

Both run the same pure function `run_chunk` (clip reference, chunk, seed, config) -> result bytes,
and every attempt draws its setup from its own seed, so the backend and the scheduling order cannot
change any result. Results come back to the driver, which alone writes files.
"""

from __future__ import annotations

import os
import pickle
import sys
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from multiprocessing import get_context

from lerobot_hop.retarget.attempt import ClipRetargeter, RetargetConfig, prepare_clip
from lerobot_hop.retarget.clips import ClipRef
from lerobot_hop.retarget.randomize import attempt_seed
from lerobot_hop.retarget.results import Chunk, ChunkResult

Task = tuple[ClipRef, Chunk]


@dataclass
class RayConfig:
    """address: None starts a local Ray instance; "auto" or "ray://host:10001" joins a cluster.
    num_cpus: CPUs of a local instance (default: all)."""

    address: str | None = None
    num_cpus: int | None = None


_LAST: dict = {}  # this process's last (clip, config) -> retargeter, reused by the clip's next chunk


def clip_retargeter(ref: ClipRef, config: RetargetConfig) -> ClipRetargeter:
    """The clip's retargeter, built once per worker for consecutive chunks of the same clip:
    loading a clip (a synthetic one is generated) can cost more than an attempt. Attempts carry
    no state between runs, so reuse cannot change a result."""
    key = (ref, pickle.dumps(config))
    if key not in _LAST:
        for previous in _LAST.values():
            previous.scene.close()
        _LAST.clear()
        _LAST[key] = ClipRetargeter(prepare_clip(ref.load(), config), config)
    return _LAST[key]


def run_chunk(ref: ClipRef, chunk: Chunk, seed: int, config: RetargetConfig) -> bytes:
    """Run a chunk's attempts; a clip that cannot be loaded or retargeted yields an error result
    instead of an exception, so one bad clip never stops a job."""
    clip_id = f"{ref.source}:{ref.key}#{ref.index}"
    try:
        retargeter = clip_retargeter(ref, config)
        clip = retargeter.clip
        clip_id = clip.clip_id
        attempts = []
        for attempt in range(chunk.start, chunk.stop):
            result = retargeter.run(retargeter.setup(attempt_seed(seed, chunk.clip_index, attempt)))
            result.metrics.update(clip_index=chunk.clip_index, attempt=attempt)
            attempts.append(result)
        source = asdict(clip.source) | clip.observation_record()  # masks per step, for provenance
        return ChunkResult(chunk, clip_id, attempts, source=source).to_bytes()
    except Exception as error:
        return ChunkResult(chunk, clip_id, error=f"{type(error).__name__}: {error}").to_bytes()


def _run_task(task: Task, seed: int, config: RetargetConfig) -> bytes:
    return run_chunk(task[0], task[1], seed, config)


def run_local(tasks: list[Task], seed: int, config: RetargetConfig, workers: int) -> Iterator[bytes]:
    """Results in completion order, from `workers` spawned processes (in-process when 1)."""
    workers = workers or os.cpu_count() or 1
    if workers == 1:
        for task in tasks:
            yield _run_task(task, seed, config)
        return
    # fork where available: a spawned worker re-imports the package (LeRobot, torch: ~10 s each).
    # The driver starts no threads before this point (run.py turns off tqdm's monitor thread).
    context = get_context("fork" if sys.platform == "linux" else "spawn")
    with ProcessPoolExecutor(workers, mp_context=context) as pool:
        pending = {pool.submit(_run_task, task, seed, config) for task in tasks}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                yield future.result()


def run_ray(tasks: list[Task], seed: int, config: RetargetConfig, ray_config: RayConfig) -> Iterator[bytes]:
    """Results in completion order from Ray tasks (one CPU each); file clips travel as bytes."""
    try:
        import ray
    except ImportError as error:
        raise SystemExit("--backend=ray needs Ray: pip install 'lerobot_policy_hop[ray]'") from error
    if not ray.is_initialized():
        ray.init(address=ray_config.address, num_cpus=ray_config.num_cpus, include_dashboard=False)
    remote = ray.remote(num_cpus=1)(run_chunk)
    config_ref = ray.put(config)
    pending = [remote.remote(ref.shippable(), chunk, seed, config_ref) for ref, chunk in tasks]
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        yield ray.get(done[0])


def run_tasks(
    tasks: list[Task], seed: int, config: RetargetConfig, backend: str, workers: int, ray_config: RayConfig
) -> Iterator[bytes]:
    if backend == "local":
        return run_local(tasks, seed, config, workers)
    if backend == "ray":
        return run_ray(tasks, seed, config, ray_config)
    raise ValueError(f"backend must be local or ray, got {backend!r}")
