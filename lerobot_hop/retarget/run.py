"""`hop-retarget` / `python -m lerobot_hop.retarget.run`: human clips -> a LeRobotDataset.

    python -m lerobot_hop.retarget.run --clips.source=synthetic --clips.num=16 --attempts=8 \\
        --output_dir=outputs/retarget/demo [--backend=ray] [--push_to_hub=true --repo_id=me/hop]

Layout of `output_dir`: work/job.json (what the results depend on), work/results/*.npz (one
file per chunk of attempts, written atomically), dataset/ (the LeRobotDataset), summary.json and
plots. Rerunning the same command after a crash or kill -9 reuses every finished chunk and
rebuilds the dataset from all of them in (clip, attempt) order: nothing is lost or duplicated.

Exit status: 0 every clip retargeted; 2 partial failure (some clips failed, the rest exported);
1 nothing exported; 130 interrupted (finished chunks are kept for the rerun).
"""

from __future__ import annotations

import json
import logging
import shutil
import sys
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

import draccus
import numpy as np
import pandas as pd
from tqdm import tqdm

from lerobot_hop.retarget.attempt import RetargetConfig
from lerobot_hop.retarget.backends import RayConfig, run_tasks
from lerobot_hop.retarget.clips import ClipsConfig, clip_refs
from lerobot_hop.retarget.contact import ContactTrace, contact_summary, describe
from lerobot_hop.retarget.results import Chunk, ChunkResult, load_result, write_atomic
from lerobot_hop.retarget.summary import summarize, write_report

SETUP_FIELDS = ("table_x", "table_y", "table_yaw", "placement_x", "placement_y", "placement_yaw")
tqdm.monitor_interval = 0  # no monitor thread: worker processes are forked (see backends.run_local)
EXIT_OK, EXIT_NOTHING, EXIT_PARTIAL, EXIT_INTERRUPTED = 0, 1, 2, 130

logger = logging.getLogger(__name__)


@dataclass
class RetargetJobConfig:
    """attempts: per clip (paper: 700) over table pose, initial joints and clip placement.
    chunk_size: attempts per work unit (the granularity of progress, resuming and scheduling).
    max_episodes_per_clip: cap on kept attempts exported per clip (None: all).
    task: per-episode task string, formatted with the clip source's fields."""

    clips: ClipsConfig = field(default_factory=ClipsConfig)
    retarget: RetargetConfig = field(default_factory=RetargetConfig)
    attempts: int = 8
    chunk_size: int = 25
    seed: int = 0
    backend: str = "local"
    workers: int = 0
    ray: RayConfig = field(default_factory=RayConfig)
    output_dir: str = "outputs/retarget"
    repo_id: str = "local/hop_retargeted"
    task: str = "manipulate the {object_name}"
    max_episodes_per_clip: int | None = None
    overwrite: bool = False
    push_to_hub: bool = False
    private: bool = False

    def fingerprint(self) -> dict:
        """What the chunk results depend on; a rerun must match it to reuse them. The depth camera
        settings count only when depth is rendered, so jobs from before depth existed resume."""
        retarget = asdict(self.retarget)
        if not self.retarget.depth:
            del retarget["depth"], retarget["camera"]
        return json.loads(
            json.dumps(
                {
                    "clips": asdict(self.clips),
                    "retarget": retarget,
                    "attempts": self.attempts,
                    "chunk_size": self.chunk_size,
                    "seed": self.seed,
                },
                default=str,
            )
        )


def plan(config: RetargetJobConfig, num_clips: int) -> list[Chunk]:
    size = max(1, config.chunk_size)
    return [
        Chunk(c, start, min(start + size, config.attempts))
        for c in range(num_clips)
        for start in range(0, config.attempts, size)
    ]


def prepare_work_dir(config: RetargetJobConfig) -> Path:
    out = Path(config.output_dir)
    work = out / "work"
    if config.overwrite:
        shutil.rmtree(work, ignore_errors=True)
    job_file = work / "job.json"
    fingerprint = config.fingerprint()
    if job_file.exists() and json.loads(job_file.read_text()) != fingerprint:
        raise SystemExit(
            f"{out} holds results of a different job (see {job_file}); "
            "use another --output_dir or --overwrite=true"
        )
    (work / "results").mkdir(parents=True, exist_ok=True)
    write_atomic(job_file, json.dumps(fingerprint, indent=2).encode())
    return work / "results"


def retarget_all(config: RetargetJobConfig, chunks: list[Chunk], refs, results_dir: Path) -> None:
    """Run every chunk without a result file, writing each result as it arrives."""
    todo = [c for c in chunks if load_result(results_dir / c.name, arrays=False) is None]
    total = sum(c.stop - c.start for c in chunks)
    done = total - sum(c.stop - c.start for c in todo)
    kept = 0
    bar = tqdm(total=total, initial=done, unit="attempt", desc="retargeting", dynamic_ncols=True)
    tasks = [(refs[c.clip_index], c) for c in todo]
    for data in run_tasks(tasks, config.seed, config.retarget, config.backend, config.workers, config.ray):
        result = ChunkResult.from_bytes(data, arrays=False)
        write_atomic(results_dir / result.chunk.name, data)
        kept += len(result.kept)
        bar.update(result.chunk.stop - result.chunk.start)
        bar.set_postfix(kept=kept, refresh=False)
    bar.close()


def collect(chunks: list[Chunk], results_dir: Path) -> tuple[pd.DataFrame, dict[int, tuple[str, str]]]:
    """Every attempt's metrics (one row each) and the clips that failed, from the result files."""
    rows, errors = [], {}
    for chunk in chunks:
        result = load_result(results_dir / chunk.name, arrays=False)
        if result.error:
            errors[chunk.clip_index] = (result.clip_id, result.error)
        rows.extend({"clip_id": result.clip_id, **a.metrics} for a in result.attempts)
    attempts = pd.DataFrame(rows)
    if errors and len(attempts):  # a clip counts as failed if any of its chunks failed
        attempts = attempts[~attempts["clip_index"].isin(list(errors))].reset_index(drop=True)
    return attempts, errors


def episodes(
    config: RetargetJobConfig,
    chunks: list[Chunk],
    results_dir: Path,
    failed: set[int],
    errors: list,
    contacts: list[ContactTrace],
):
    """Kept attempts as export Episodes, in (clip, attempt) order; collects their tracking errors
    and contact traces."""
    from lerobot_hop.datasets.export import Episode

    cap = config.max_episodes_per_clip
    per_clip: Counter[int] = Counter()
    for chunk in chunks:
        if chunk.clip_index in failed:
            continue
        result = load_result(results_dir / chunk.name)
        for attempt, a in result.kept:
            if cap is not None and per_clip[chunk.clip_index] >= cap:
                break
            per_clip[chunk.clip_index] += 1
            errors.append(a.errors)
            contacts.append(ContactTrace.from_arrays(a.contacts))
            m, source = a.metrics, result.source
            yield Episode(
                states=a.states,
                actions=a.actions,
                pointclouds=a.pointclouds,
                task=config.task.format(**source),
                provenance={
                    "clip_index": chunk.clip_index,
                    "clip_id": result.clip_id,
                    **{f"source_{k}": v for k, v in source.items()},
                    "attempt": attempt,
                    "attempt_seed": m["seed"],
                    "max_tracking_error_m": m["max_error"],
                    "mean_tracking_error_m": m["mean_error"],
                    **{k: m[k] for k in SETUP_FIELDS},
                    **{k: v for k, v in m.items() if k.startswith("camera_")},  # with depth
                },
                depth=a.depth,
            )


def run(config: RetargetJobConfig) -> int:
    from lerobot_hop.datasets.export import ATTEMPTS_FILE, PROVENANCE_FILE, push_dataset, write_dataset

    start = time.perf_counter()
    out = Path(config.output_dir)
    refs = clip_refs(config.clips)
    chunks = plan(config, len(refs))
    results_dir = prepare_work_dir(config)
    try:
        retarget_all(config, chunks, refs, results_dir)
    except KeyboardInterrupt:
        logger.warning(
            f"interrupted; finished chunks are kept in {results_dir}: rerun the same command to resume"
        )
        return EXIT_INTERRUPTED
    attempts, clip_errors = collect(chunks, results_dir)
    for index, (clip_id, error) in sorted(clip_errors.items()):
        logger.warning(f"clip {index} ({clip_id}) skipped: {error}")

    kept_errors: list[np.ndarray] = []
    kept_contacts: list[ContactTrace] = []
    dataset_root = out / "dataset"
    prune = config.retarget.prune
    kept_rule = (
        f"kept when every fingertip stays within {prune.max_error * 100:.0f} cm of its target (the rest "
        f"of the hand within {prune.max_hand_error * 100:.0f} cm), the robot never touches the table or "
        "floor"
    )
    if prune.min_contact_preserved is not None:
        kept_rule += f" and keeps at least {prune.min_contact_preserved:.0%} of the human's contact frames"
    description = (
        f"Retargeted by lerobot-hop (HOP, CoRL 2024) from {config.clips.source} hand-object clips onto an "
        f"xArm7 + Allegro hand in MuJoCo: {config.attempts} attempts per clip, {kept_rule}. "
        f"Provenance per episode: {PROVENANCE_FILE}; every attempt: {ATTEMPTS_FILE}."
    )

    def card() -> str:  # the fidelity sentence needs every exported episode
        contacts = contact_summary(ContactTrace.concatenate(kept_contacts), config.retarget.contact)
        return f"{description} {describe(contacts)}"

    try:
        write_dataset(
            episodes(config, chunks, results_dir, set(clip_errors), kept_errors, kept_contacts),
            dataset_root,
            config.repo_id,
            attempts=attempts,
            description=card,
        )
        exported = True
    except ValueError as error:
        logger.error(f"no dataset written: {error}")
        shutil.rmtree(dataset_root, ignore_errors=True)
        exported = False

    errors = np.concatenate(kept_errors) if kept_errors else np.zeros((0,))
    contacts = ContactTrace.concatenate(kept_contacts)
    summary = summarize(
        attempts, clip_errors, len(refs), errors, prune.max_error, contacts, config.retarget.contact
    )
    status = EXIT_NOTHING if not exported else EXIT_PARTIAL if clip_errors else EXIT_OK
    summary.update(
        status={EXIT_OK: "success", EXIT_PARTIAL: "partial", EXIT_NOTHING: "failed"}[status],
        exit_code=status,
        episodes=len(kept_errors),
        dataset=str(dataset_root) if exported else None,
        repo_id=config.repo_id,
        elapsed_s=time.perf_counter() - start,
    )
    paths = write_report(summary, attempts, errors, contacts, out)
    if exported and config.push_to_hub:
        push_dataset(dataset_root, config.repo_id, private=config.private, description=card())
    preserved = summary["contact_preserved"]["overall"]
    logger.info(
        f"{summary['status']}: kept {summary['kept']}/{summary['attempts']} attempts "
        f"({summary['keep_rate']:.0%}) from {summary['clips_retargeted']}/{len(refs)} clips; "
        f"contact frames preserved: {'n/a' if preserved is None else f'{preserved:.0%}'}; "
        f"dataset: {summary['dataset']}; summary: {paths[0]}"
    )
    return status


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    return run(draccus.parse(RetargetJobConfig, args=argv))


if __name__ == "__main__":
    sys.exit(main())
