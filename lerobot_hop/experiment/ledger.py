"""The results ledger: every finished result of a grid as a small record committed under `results/`,
so results outlive the machine that made them (`outputs/` is only a cache).

    <ledger_dir>/<task>/<arm>/n<N>_s<seed>/<label>.<fingerprint>.json    label: train, val_001000,
                                                                          selection, test_<condition>,
                                                                          test_step<S>
    <ledger_dir>/<task>/<arm>/n<N>_s<seed>/checkpoint.<fingerprint>/     the selected checkpoint
    <ledger_dir>/priors/<prior>/train.<fingerprint>.json                 a prior's training
    <release_dir>/<prior>/                                               the prior's weights + model card

A unit's fingerprint hashes its command (paths inside the output dir written relative to it, the
interpreter by name, the device left out: records say which device made them) and the fingerprints
of the units it reads, so a change anywhere upstream gives every result below it a new fingerprint,
and a record is only ever read for the exact configuration that made it. The planner treats a result
whose record exists as done on any machine (`Ledger.plan`), the report reads records only, and a
checkpoint the ledger holds (a released prior, a selected BC checkpoint) replaces the unit that
would have trained it.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

from lerobot_hop.experiment.units import Unit, console

SCHEMA = "lerobot-hop/ledger/1"
DEVICE_FLAG = "--policy.device="
POLICY_PATH_FLAG = "--policy.path="


def canonical_command(command: list[str], output_dir: Path) -> list[str]:
    """The command as the fingerprint sees it: the same on every machine and output dir."""
    bin_dir = str(Path(sys.executable).parent)
    out = []
    for arg in command:
        if arg.startswith(DEVICE_FLAG):
            continue
        if arg == sys.executable or arg.startswith(bin_dir + os.sep):
            arg = Path(arg).name
        out.append(arg.replace(str(output_dir), "<out>"))
    return out


def fingerprints(units: list[Unit], output_dir: Path) -> dict[Path, str]:
    """Each unit's fingerprint (by its workdir): its canonical command and its inputs' fingerprints."""
    memo: dict[Path, str] = {}

    def of(unit: Unit) -> str:
        if unit.workdir not in memo:
            payload = {
                "command": canonical_command(unit.command, output_dir),
                "needs": sorted(map(of, unit.needs)),
            }
            memo[unit.workdir] = hashlib.sha256(json.dumps(payload).encode()).hexdigest()[:16]
        return memo[unit.workdir]

    for unit in units:
        of(unit)
    return memo


@dataclass(frozen=True)
class Result:
    """A unit whose outcome the ledger keeps."""

    unit: Unit
    kind: str  # "train" (a prior or a BC run), "validation", "selection" or "test"
    cell: dict  # what it belongs to: {task, arm, num_demos, seed} or {prior}
    label: str  # file name stem: train, val_001000, selection, test_nominal, test_step9000
    fields: dict  # what the record adds about it (step, condition)
    checkpoint: Path | None = None  # the checkpoint this unit makes that the ledger keeps
    selection: Unit | None = None  # a test's: the selection that chose its checkpoint


# lerobot-train logs "step:100 smpl:6K ep:29 epch:0.58 loss:0.279 ..." every log_freq steps; it
# prints steps >= 1000 rounded ("1K"), so a line's step is counted instead, from the run's start or
# from the checkpoint a resumed run starts at ("Checkpoint policy after step N" when it is saved).
LOSS = re.compile(r"\bstep:\S+ .*?\bloss:([0-9.eE+-]+)(?:.*?\bstep_s:([0-9.eE+-]+))?")
CHECKPOINT = re.compile(r"Checkpoint policy after step (\d+)")
COMMAND_LINE = re.compile(r"\$ (?=/)")  # the unit runner's `$ <absolute path of the program> ...`


def _logged(log: Path, log_freq: int) -> dict[int, tuple[float, float | None]]:
    """step -> (training loss, mean seconds per step over its log window) from a lerobot-train log. A
    resumed run (the unit runner appends its `$ command` line to the log) goes on from the last
    checkpoint, and its lines replace those the interrupted run logged past that checkpoint."""
    if not log.exists():
        return {}
    logged: dict[int, tuple[float, float | None]] = {}
    step = checkpointed = commands = 0
    # tqdm ends its lines with \r; a killed run leaves its last one open, so a resumed run's `$ `
    # line may follow it on the same line
    text = COMMAND_LINE.sub("\n$ ", log.read_text(errors="replace").replace("\r", "\n"))
    for line in text.splitlines():
        if line.startswith("$ "):
            commands += 1
            step = checkpointed if commands > 1 else 0
        elif match := CHECKPOINT.search(line):
            checkpointed = int(match.group(1))
        for match in LOSS.finditer(line):
            step += log_freq
            logged[step] = (float(match.group(1)), float(match.group(2)) if match.group(2) else None)
    return dict(sorted(logged.items()))


def loss_curve(log: Path, log_freq: int) -> list[tuple[int, float]]:
    """(step, training loss) pairs from a lerobot-train log, a resumed run's included."""
    return [(step, loss) for step, (loss, _) in _logged(log, log_freq).items()]


def training_seconds(log: Path, log_freq: int) -> float | None:
    """The optimisation's own time (data + update, LeRobot's step_s) summed over every logged window,
    across resumes: what a run costs without its start-up, checkpoint saving or interruptions."""
    times = [seconds for _, seconds in _logged(log, log_freq).values()]
    return sum(times) * log_freq if times and None not in times else None


def episodes(info_path: Path) -> dict:
    """Per-episode outcomes, in episode (seed) order, from lerobot-eval's eval_info.json; with
    LeRobot >= 0.7 also the task's milestones each episode reached (`milestones`: name -> one bool
    per episode, from the env's `info["metrics"]`, as lerobot-eval keeps them per episode)."""
    info = json.loads(info_path.read_text())
    metrics = [task["metrics"] for task in info["per_task"]]
    overall = info["overall"]
    outcome = {
        "successes": [bool(s) for m in metrics for s in m["successes"]],
        "max_rewards": [float(r) for m in metrics for r in m["max_rewards"]],
        "sum_rewards": [float(r) for m in metrics for r in m["sum_rewards"]],
        "success_rate": overall["pc_success"] / 100,
        "n_episodes": overall["n_episodes"],
        "avg_max_reward": overall["avg_max_reward"],
        "avg_sum_reward": overall["avg_sum_reward"],
    }
    reached = [e.get("metrics") or {} for m in metrics for e in m.get("per_episode", [])]
    names = [k.removeprefix("reached_") for k in (reached[0] if reached else {}) if k.startswith("reached_")]
    if names and len(reached) == len(outcome["successes"]):
        outcome["milestones"] = {n: [bool(e.get(f"reached_{n}", 0.0)) for e in reached] for n in names}
    return outcome


def environment(threads: str | None = None) -> dict:
    """Where a record was made: versions, commit, CPU, the unit's torch threads (None: its default)."""
    import lerobot
    import mujoco
    import torch

    def git(*args: str) -> str:
        try:
            return subprocess.run(["git", *args], capture_output=True, text=True, timeout=10).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""

    cpu = platform.processor()
    with contextlib.suppress(OSError, StopIteration):
        cpu = next(
            line.split(":", 1)[1].strip()
            for line in Path("/proc/cpuinfo").read_text().splitlines()
            if line.startswith("model name")
        )
    return {
        "python": platform.python_version(),
        "lerobot": lerobot.__version__,
        "torch": torch.__version__,
        "mujoco": mujoco.__version__,
        "commit": git("rev-parse", "HEAD"),
        "dirty": bool(git("status", "--porcelain", "--untracked-files=no", "--", "lerobot_hop")),
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "threads": threads,
        "platform": platform.platform(),
    }


def core_seconds(record: dict, key: str = "seconds") -> float | None:
    """A record's `key` seconds times the torch threads its unit ran with: the cost in core-seconds
    (one thread where none was recorded: the grid's `jobs: 2` ran each unit on one)."""
    value = record.get(key)
    return value * int(record["environment"].get("threads") or 1) if value else None


def _threads_of(unit: Unit) -> str | None:
    """The torch threads a finished unit ran with, from its done marker."""
    with contextlib.suppress(OSError, ValueError):
        return json.loads(unit.done.read_text()).get("threads")
    return None


class Ledger:
    """The records of one plan's results, read and written by fingerprint."""

    def __init__(
        self, root: Path, release_dir: Path, output_dir: Path, units: list[Unit], results: list[Result]
    ):
        self.root, self.release_dir, self.output_dir = root, release_dir, output_dir
        self.fingerprint = fingerprints(units, output_dir)
        self.results = {r.unit.workdir: r for r in results}

    def path(self, result: Result) -> Path:
        cell = result.cell
        folder = (
            self.root / "priors" / cell["prior"]
            if "prior" in cell
            else self.root / cell["task"] / cell["arm"] / f"n{cell['num_demos']}_s{cell['seed']}"
        )
        return folder / f"{result.label}.{self.fingerprint[result.unit.workdir]}.json"

    def kept_checkpoint(self, result: Result) -> Path:
        """Where the ledger keeps a result's checkpoint: a prior's release folder, else beside its record."""
        if "prior" in result.cell:
            return self.release_dir / result.cell["prior"]
        return self.path(result).parent / f"checkpoint.{self.fingerprint[result.unit.workdir]}"

    def record(self, unit: Unit) -> dict | None:
        result = self.results.get(unit.workdir)
        if result is None:
            return None
        path = self.path(result)
        return json.loads(path.read_text()) if path.exists() else None

    def core_seconds_per_step(self, train: Unit) -> float | None:
        """A recorded training run's cost per step, in core-seconds (across its resumes)."""
        record = self.record(train)
        seconds = core_seconds(record, "training_seconds") if record else None
        return seconds / record["steps"] if seconds else None

    def has(self, unit: Unit) -> bool:
        result = self.results.get(unit.workdir)
        return result is not None and self.path(result).exists()

    def _checkpoint_ready(self, result: Result) -> bool:
        kept = self.kept_checkpoint(result)
        if not (kept / "config.json").exists():
            return False
        stamp = kept / "ledger.json"
        return (
            stamp.exists()
            and json.loads(stamp.read_text())["fingerprint"] == self.fingerprint[result.unit.workdir]
        )

    def write(self, unit: Unit, seconds: float | None) -> Path | None:
        """Record a finished unit and keep its checkpoint; returns the record's path."""
        result = self.results.get(unit.workdir)
        if result is None:
            return None
        record = {
            "schema": SCHEMA,
            "kind": result.kind,
            "fingerprint": self.fingerprint[unit.workdir],
            "name": unit.name,
            **result.cell,
            **result.fields,
            **self.describe(result),
            "seconds": seconds,
            "command": unit.command,
            "canonical_command": canonical_command(unit.command, self.output_dir),
            "device": next((a.split("=", 1)[1] for a in unit.command if a.startswith(DEVICE_FLAG)), None),
            "recorded_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "environment": environment(_threads_of(unit)),
        }
        path = self.path(result)
        path.parent.mkdir(parents=True, exist_ok=True)
        if result.checkpoint is not None and result.checkpoint.exists():
            self.keep_checkpoint(result)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(record, indent=1))
        tmp.replace(path)  # atomic: a killed process never leaves half a record
        return path

    def released(self, unit: Unit) -> list[Path]:
        """The checkpoint folder the ledger keeps for `unit` (a prior's release gets its model card)."""
        result = self.results.get(unit.workdir)
        if result is None or result.checkpoint is None or not self._checkpoint_ready(result):
            return []
        kept = self.kept_checkpoint(result)
        if "prior" in result.cell and (record := self.record(unit)) is not None:
            summaries = [n.workdir / "summary.json" for n in unit.needs]
            summary = next((json.loads(p.read_text()) for p in summaries if p.exists()), None)
            (kept / "README.md").write_text(model_card(kept, record, self.path(result), summary))
        return [kept]

    def keep_checkpoint(self, result: Result) -> Path:
        """Copy the weights, config and processors of `result.checkpoint` (no optimizer state)."""
        kept = self.kept_checkpoint(result)
        partial = kept.with_name(kept.name + ".partial")
        shutil.rmtree(partial, ignore_errors=True)
        shutil.copytree(result.checkpoint.resolve(), partial)
        (partial / "ledger.json").write_text(
            json.dumps({"fingerprint": self.fingerprint[result.unit.workdir], "unit": result.unit.name})
        )
        shutil.rmtree(kept, ignore_errors=True)  # a prior's model card is written anew (`released`)
        partial.replace(kept)
        return kept

    def describe(self, result: Result) -> dict:
        """What a finished unit's own outputs say, for its record."""
        out = result.unit.workdir
        if result.kind == "train":
            log, log_freq = result.unit.log, result.fields["log_freq"]
            curve = loss_curve(log, log_freq)
            return {
                "loss_curve": curve,
                "final_loss": curve[-1][1] if curve else None,
                "training_seconds": training_seconds(log, log_freq),
            }
        if result.kind == "selection":
            return json.loads((out / "selection.json").read_text())
        outcome = episodes(out / "eval_info.json")
        if result.kind == "test" and result.selection is not None:
            selection = self.record(result.selection) or json.loads(
                (result.selection.workdir / "selection.json").read_text()
            )
            outcome["checkpoint_step"] = selection["selected_step"]
            outcome["validation_scores"] = selection["scores"]
        return outcome

    def plan(self, units: list[Unit]) -> tuple[list[Unit], list[Unit]]:
        """(the units still to run, the units the ledger covers). A result with a record is done; a
        unit that only feeds recorded results is not needed; a checkpoint the ledger keeps replaces
        the unit that trains it wherever that unit's own output is gone."""
        rewired = {u.workdir: self._rewired(u) for u in units}
        wanted = [u for u in units if u.workdir in self.results and not self.has(u)]
        needed: set[Path] = set()

        def need(unit: Unit) -> None:
            if unit.workdir not in needed:
                needed.add(unit.workdir)
                for n in rewired[unit.workdir].needs:
                    need(n)

        for unit in wanted:
            need(unit)
        to_run = [rewired[u.workdir] for u in units if u.workdir in needed]
        covered = [u for u in units if u.workdir not in needed]
        return to_run, covered

    def _rewired(self, unit: Unit) -> Unit:
        """`unit` reading the ledger's copy of a checkpoint whose producer's output is gone (or is an
        earlier run's, on other inputs)."""
        command, needs = list(unit.command), []
        for need in unit.needs:
            result = self.results.get(need.workdir)
            if (
                result is not None
                and result.checkpoint is not None
                and (not result.checkpoint.exists() or not need.finished(self.fingerprint[need.workdir]))
                and self.has(need)
                and self._checkpoint_ready(result)
            ):
                local, kept = str(result.checkpoint), str(self.kept_checkpoint(result))
                command = [POLICY_PATH_FLAG + kept if a == POLICY_PATH_FLAG + local else a for a in command]
            else:
                needs.append(need)
        if command == unit.command:
            return unit
        return replace(unit, command=command, needs=tuple(needs))

    def sync(self, units: list[Unit]) -> list[Path]:
        """Record every result finished here (`unit_done.json`, same command and fingerprint) that has
        no record yet."""
        written = []
        for unit in units:
            if unit.workdir in self.results and unit.done.exists() and not self.has(unit):
                done = json.loads(unit.done.read_text())
                if done.get("command") != unit.command:
                    console.print(f"[yellow]not recorded: {unit.name} ran another command[/]")
                    continue
                # a result stamped before runs carried fingerprints is taken by its command alone
                if done.get("fingerprint", self.fingerprint[unit.workdir]) != self.fingerprint[unit.workdir]:
                    console.print(f"[yellow]not recorded: {unit.name} ran on other inputs[/]")
                    continue
                written.append(self.write(unit, done.get("seconds")))
        return [p for p in written if p]


def commit(paths: list[Path], message: str, attempts: int = 5) -> bool:
    """`git add` + `git commit` of `paths` only (other staged work is left alone); retried while
    another git process holds the index."""
    if not paths:
        return False
    for attempt in range(attempts):
        added = subprocess.run(["git", "add", "--", *map(str, paths)], capture_output=True, text=True)
        if added.returncode == 0:
            done = subprocess.run(
                ["git", "commit", "-q", "-m", message, "--", *map(str, paths)], capture_output=True, text=True
            )
            if done.returncode == 0:
                return True
            if "nothing to commit" in done.stdout + done.stderr:
                return False
        time.sleep(2 + 3 * attempt)
    console.print(f"[red]could not commit {len(paths)} ledger paths; they stay on disk[/]")
    return False


def _shown(path: Path) -> str:
    """A path as a user of this checkout would type it: relative to the working dir when inside it."""
    try:
        return path.resolve().relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return path.as_posix()


def _object_encoder(folder: Path) -> str:
    """The encoder a prior's object observation goes through, as the policy itself resolves it."""
    from lerobot_hop.policies.hop.configuration_hop import HOPConfig  # lerobot only when a card is written

    config = HOPConfig.from_pretrained(folder)
    if config.uses_pointcloud:
        return f"PointNet {config.pointnet_hidden_dims}"
    key = config.object_feature_key
    shape = "×".join(map(str, config.input_features[key].shape))
    norm = " with GroupNorm" if config.depth_norm == "group" else ""
    pooling = (
        "global mean"
        if config.depth_pooling == "mean"
        else f"{config.depth_keypoints}-keypoint spatial softmax"
    )
    return (
        f"depth CNN {config.depth_channels}{norm} on `{key}` {shape}"
        f" (area-averaged by {config.depth_downsample}), pooled by a {pooling}"
    )


def model_card(folder: Path, record: dict, record_path: Path, corpus: dict | None) -> str:
    """A released prior's README: what it was trained on and how, and how to finetune it."""
    config = json.loads((folder / "config.json").read_text())
    size = sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())
    env = record["environment"]
    loss = "unknown" if record.get("final_loss") is None else f"{record['final_loss']:.4f}"
    options = (
        "`mask_object_observation=true` (the hand-only ablation: the object observation is masked)"
        if config.get("mask_object_observation")
        else f"object observation: {config.get('object_observation', 'pointcloud')}"
    )
    lines = [
        f"# HOP prior `{record['prior']}` (lerobot-hop)",
        "",
        "A `hop` policy (LeRobot policy type, plugin `lerobot_policy_hop`) pretrained on next-action "
        "prediction over robot trajectories retargeted from synthetic human hand-object clips "
        "(`hop-retarget`, xArm7 + Allegro in MuJoCo). Released once so that every BC run of the grid, "
        "on any machine, finetunes the same weights.",
        "",
        "## Finetune it",
        "",
        "```bash",
        f"lerobot-train --policy.path={_shown(folder)} \\",
        "    --dataset.repo_id=local/DEMOS --dataset.root=DEMOS_DIR \\",
        "    --policy.push_to_hub=false --steps=6000 --batch_size=64 --output_dir=outputs/my_finetune",
        "```",
        "",
        "## Network",
        "",
        f"- {config['dim_model']} wide, {config['n_layers']} layers, {config['n_heads']} heads, "
        f"{_object_encoder(folder)}, {config['n_obs_steps']}-step context; {options}",
        f"- files: {size / 1e6:.2f} MB (`model.safetensors`, `config.json`, the processors' stats)",
        "",
        "## Training",
        "",
        f"- {record['steps']} steps at batch {record['batch_size']}, final training loss {loss}",
        f"- {record['seconds'] or 0:.0f} s on {env['cpu']} (torch threads: {env['threads'] or 'all'}), "
        f"LeRobot {env['lerobot']}, torch {env['torch']}, commit {env['commit'][:10]}",
        f"- fingerprint `{record['fingerprint']}` (of its command and its corpus's; the ledger record: "
        f"`{_shown(record_path)}`)",
        "",
        "```",
        " ".join(record["canonical_command"]),
        "```",
    ]
    if corpus:
        error = corpus.get("kept_tracking_error_m", {})
        lines += [
            "",
            "## Corpus",
            "",
            f"- {corpus['clips']} synthetic clips, {corpus['attempts']} retargeting attempts, "
            f"{corpus['kept']} kept ({corpus['keep_rate']:.0%}) as episodes",
            f"- kept tracking error: median {error.get('median') or 0:.4f} m, "
            f"p95 {error.get('p95') or 0:.4f} m",
        ]
    lines += arm_coverage(folder)
    return "\n".join(lines) + "\n"


def arm_coverage(folder: Path) -> list[str]:
    """The model card's table of where the prior's arm worked: its training data's arm joints (mean,
    std, range of `observation.state`, from the normaliser's statistics; not LeRobot's aggregated
    quantiles, which bound the episodes' quantiles rather than estimate the data's) beside the
    limits. A prior whose corpus works in another inverse-kinematics branch than the tasks' knows
    arm motion the tasks never use."""
    from safetensors.numpy import load_file

    from lerobot_hop.robot import ARM_JOINTS, joint_limits

    stats = next(folder.glob("policy_preprocessor_step_*_normalizer_processor.safetensors"), None)
    keys = [f"observation.state.{name}" for name in ("mean", "std", "min", "max")]
    values = load_file(stats) if stats else {}
    if not all(k in values for k in keys):
        return []
    limits = joint_limits()[: len(ARM_JOINTS)]
    rows = [
        f"| {name} | " + " | ".join(f"{values[k][j]:.2f}" for k in keys) + f" | {lo:.2f} … {hi:.2f} |"
        for j, (name, (lo, hi)) in enumerate(zip(ARM_JOINTS, limits, strict=True))
    ]
    return [
        "",
        "## Where its arm worked",
        "",
        "The training data's arm joints (rad; compare a task's demos before finetuning on them):",
        "",
        "| joint | mean | std | min | max | limits |",
        "|---|---|---|---|---|---|",
        *rows,
    ]
