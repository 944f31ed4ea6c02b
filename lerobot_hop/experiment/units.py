"""Cached units of work: a command, the file that proves it finished, and what a killed run leaves.

A finished unit is never redone; an interrupted one is cleared and rerun (lerobot-train refuses an
existing output directory) unless its command resumes by itself (hop-retarget reuses its chunks).
A unit whose inputs are missing (an earlier unit failed) is skipped, so one failed run never stops
the rest of an experiment. Each unit's output goes to its own log file beside its outputs.
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

console = Console()


@dataclass(frozen=True)
class Unit:
    name: str
    command: list[str]
    workdir: Path  # the unit's output directory
    needs: tuple[Unit, ...] = ()  # units whose outputs this one reads
    resumes: bool = False  # the command continues an interrupted run of itself
    ok_exit_codes: tuple[int, ...] = (0,)
    env: dict[str, str] = field(default_factory=dict)

    @property
    def log(self) -> Path:
        return self.workdir.parent / f"{self.workdir.name}.log"

    @property
    def done(self) -> Path:
        """Written by the runner once the command has succeeded: the only proof of completion."""
        return self.workdir / "unit_done.json"


@dataclass
class Outcome:
    unit: Unit
    status: str  # "done" (earlier), "ran", "failed", "blocked"
    seconds: float = 0.0
    detail: str = ""


def last_line(path: Path, limit: int = 4096) -> str:
    """The last progress line of a log (tqdm rewrites its line with carriage returns)."""
    if not path.exists():
        return ""
    with path.open("rb") as f:
        f.seek(max(0, path.stat().st_size - limit))
        tail = f.read().decode(errors="replace")
    lines = [line.strip() for line in tail.replace("\r", "\n").split("\n") if line.strip()]
    return lines[-1] if lines else ""


def run_unit(unit: Unit, progress: Progress | None = None, task_id: int | None = None) -> Outcome:
    if unit.done.exists():
        return Outcome(unit, "done")
    missing = [need.name for need in unit.needs if not need.done.exists()]
    if missing:
        return Outcome(unit, "blocked", detail=f"needs {', '.join(missing)}")
    if unit.workdir.exists() and not unit.resumes:
        console.print(f"[yellow]clearing an interrupted run: {unit.workdir}[/]")
        shutil.rmtree(unit.workdir)
    unit.workdir.parent.mkdir(parents=True, exist_ok=True)
    console.print(f"[bold]{unit.name}[/]\n[dim]$ {shlex.join(unit.command)}[/]")
    started = time.perf_counter()
    env = {**os.environ, **unit.env}
    with unit.log.open("w") as log:
        log.write(f"$ {shlex.join(unit.command)}\n")
        log.flush()
        process = subprocess.Popen(unit.command, stdout=log, stderr=subprocess.STDOUT, env=env)
        while process.poll() is None:
            if progress is not None and task_id is not None:
                progress.update(task_id, description=f"{unit.name}: {last_line(unit.log)[:80]}")
            time.sleep(1.0)
    seconds = time.perf_counter() - started
    if process.returncode not in unit.ok_exit_codes or not unit.workdir.exists():
        detail = f"exit status {process.returncode}; log: {unit.log}"
        console.print(f"[red]✗ {unit.name}[/] ({detail})")
        return Outcome(unit, "failed", seconds, detail)
    record = {"command": unit.command, "seconds": seconds, "exit_code": process.returncode}
    unit.done.write_text(json.dumps(record, indent=2))
    console.print(f"[green]✓ {unit.name}[/] in {seconds:.0f} s")
    return Outcome(unit, "ran", seconds)


def run_units(units: list[Unit]) -> list[Outcome]:
    """Run every unit in order, with an overall progress bar; returns what happened to each."""
    outcomes = []
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=console, transient=False) as progress:
        task_id = progress.add_task("experiment", total=len(units))
        for unit in units:
            outcome = run_unit(unit, progress, task_id)
            if outcome.status == "blocked":
                console.print(f"[yellow]- {unit.name}[/] skipped: {outcome.detail}")
            outcomes.append(outcome)
            progress.advance(task_id)
        progress.update(task_id, description="experiment")
    return outcomes
