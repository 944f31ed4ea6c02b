"""Cached units of work: a command, the file that proves it finished, and what a killed run leaves.

A finished unit is never redone; an interrupted one is cleared and rerun (lerobot-train refuses an
existing output directory) unless its command resumes by itself (hop-retarget reuses its chunks).
A unit whose inputs are missing (an earlier unit failed) is skipped, so one failed run never stops
the rest of an experiment. Each unit's output goes to its own log file beside its outputs. A unit
runs under a lock file, so parts of one grid started as separate processes never share a unit.
"""

from __future__ import annotations

import fcntl
import json
import os
import shlex
import shutil
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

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
    # else, once `resume_marker` exists (e.g. lerobot-train's last checkpoint), an interrupted run is
    # continued by `resume_command` (e.g. lerobot-train --resume=true) instead of being cleared
    resume_command: list[str] | None = None
    resume_marker: Path | None = None
    ok_exit_codes: tuple[int, ...] = (0,)
    env: dict[str, str] = field(default_factory=dict)
    # runs alone, on every core: a unit one core would take longer than a session to finish
    exclusive: bool = False

    @property
    def log(self) -> Path:
        return self.workdir.parent / f"{self.workdir.name}.log"

    @property
    def done(self) -> Path:
        """Written by the runner once the command has succeeded: the only proof of completion."""
        return self.workdir / "unit_done.json"

    @property
    def started(self) -> Path:
        """The fingerprint of the run in `workdir` (beside it: lerobot-train refuses a non-empty
        output dir), so a killed run is resumed only if its inputs are still the same."""
        return self.workdir.parent / f".{self.workdir.name}.fingerprint"

    def finished(self, fingerprint: str | None = None) -> bool:
        """Done, and (given the unit's fingerprint, `ledger.fingerprints`) done with these inputs: a
        command's text can stay the same while what it reads changes (a retrained prior in the same
        folder), and such a result is not this unit's."""
        if not self.done.exists():
            return False
        return fingerprint is None or json.loads(self.done.read_text()).get("fingerprint") == fingerprint


@dataclass
class Outcome:
    unit: Unit
    status: str  # "done" (earlier), "ran", "failed", "blocked", "busy" (another process runs it)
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


def claim(unit: Unit) -> IO | None:
    """An exclusive lock on the unit for this process, or None while another process holds it."""
    unit.workdir.parent.mkdir(parents=True, exist_ok=True)
    handle = (unit.workdir.parent / f".{unit.workdir.name}.lock").open("w")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        return None
    return handle


@dataclass
class Running:
    unit: Unit
    process: subprocess.Popen
    lock: IO
    threads: str | None = None  # the unit's OMP_NUM_THREADS (None: torch's default)
    fingerprint: str | None = None
    started: float = field(default_factory=time.perf_counter)


def start_unit(
    unit: Unit, env: dict[str, str] | None = None, fingerprint: str | None = None
) -> Outcome | Running:
    """Start `unit` (an Outcome instead when it is done, blocked, or running in another process).

    With its `fingerprint`, what an earlier run with other inputs left (done or interrupted) is
    cleared and rerun, never taken as this unit's result nor resumed."""
    if unit.finished(fingerprint):
        return Outcome(unit, "done")
    missing = [need.name for need in unit.needs if not need.done.exists()]
    if missing:
        return Outcome(unit, "blocked", detail=f"needs {', '.join(missing)}")
    lock = claim(unit)
    if lock is None:
        return Outcome(unit, "busy", detail="running in another process")
    if unit.finished(fingerprint):  # the other process finished it just before we took the lock
        lock.close()
        return Outcome(unit, "done")
    command, log_mode = unit.command, "w"
    same_inputs = fingerprint is None or (unit.started.exists() and unit.started.read_text() == fingerprint)
    if unit.workdir.exists() and (not unit.resumes or not same_inputs):
        resumable = unit.resume_command and unit.resume_marker is not None and unit.resume_marker.exists()
        if resumable and same_inputs:
            console.print(f"[yellow]resuming an interrupted run: {unit.workdir}[/]")
            command, log_mode = unit.resume_command, "a"
        else:
            why = "an interrupted run" if same_inputs else "a run on earlier inputs"
            console.print(f"[yellow]clearing {why}: {unit.workdir}[/]")
            shutil.rmtree(unit.workdir)
    if fingerprint is not None:
        unit.started.write_text(fingerprint)
    console.print(f"[bold]{unit.name}[/]\n[dim]$ {shlex.join(command)}[/]")
    with unit.log.open(log_mode) as log:
        if log_mode == "a":
            log.write("\n")  # a killed run leaves its last progress line open
        log.write(f"$ {shlex.join(command)}\n")
        log.flush()
        env = {**os.environ, **(env or {}), **unit.env}
        process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=env)
    return Running(unit, process, lock, threads=env.get("OMP_NUM_THREADS"), fingerprint=fingerprint)


def finish_unit(running: Running) -> Outcome:
    """The outcome of a unit whose process has exited; records success in `unit.done`."""
    unit, seconds = running.unit, time.perf_counter() - running.started
    try:
        if running.process.returncode not in unit.ok_exit_codes or not unit.workdir.exists():
            detail = f"exit status {running.process.returncode}; log: {unit.log}"
            console.print(f"[red]✗ {unit.name}[/] ({detail})")
            return Outcome(unit, "failed", seconds, detail)
        record = {
            "command": unit.command,
            "seconds": seconds,
            "exit_code": running.process.returncode,
            "threads": running.threads,
            "fingerprint": running.fingerprint,
        }
        unit.done.write_text(json.dumps(record, indent=2))
        console.print(f"[green]✓ {unit.name}[/] in {seconds:.0f} s")
        return Outcome(unit, "ran", seconds)
    finally:
        running.lock.close()


def run_unit(unit: Unit) -> Outcome:
    """Run one unit to its end, in the foreground."""
    started = start_unit(unit)
    if isinstance(started, Outcome):
        return started
    started.process.wait()
    return finish_unit(started)


def stop(running: Running, grace_s: float = 30.0) -> None:
    """End a unit's process (terminate, then kill after `grace_s`); it stays unfinished, so rerun."""
    if running.process.poll() is None:
        running.process.terminate()
        try:
            running.process.wait(grace_s)
        except subprocess.TimeoutExpired:
            running.process.kill()
            running.process.wait()
    running.lock.close()
    console.print(f"[yellow]stopped {running.unit.name}[/] (it resumes or reruns next time)")


@contextmanager
def stopped_if_interrupted(running: list[Running]) -> Iterator[None]:
    """Stop every unit still in `running` when the block is left by an exception (Ctrl-C, SIGTERM)."""
    try:
        yield
    except BaseException:
        for job in running:
            stop(job)
        raise


@contextmanager
def sigterm_exits() -> Iterator[None]:
    """Within this block SIGTERM raises SystemExit, so `kill <runner>` unwinds like Ctrl-C does."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def exit_on_sigterm(signum: int, frame: object) -> None:
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, exit_on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _threads(count: int) -> dict[str, str]:
    return {"OMP_NUM_THREADS": str(count), "MKL_NUM_THREADS": str(count)}


def run_units(
    units: list[Unit],
    jobs: int = 1,
    on_finish: Callable[[Outcome], None] | None = None,
    fingerprints: dict[Path, str] | None = None,
) -> list[Outcome]:
    """Run every unit, up to `jobs` at once, each as soon as its inputs are done; in plan order else.

    With jobs > 1 each unit's torch gets cores // jobs threads (OMP_NUM_THREADS, unless set): on a
    small CPU, two processes each using every core slow each other down many times over. An
    `exclusive` unit waits for the running ones to end, holds back the units after it, and runs
    alone with a torch thread per core (OMP_NUM_THREADS set or not). A unit
    another process is running (a part of the same grid started separately) is waited for, not
    cleared, and taken over if that process dies. `on_finish` sees each unit that ran here as soon
    as it ends (the ledger records it). `fingerprints` (by workdir) tell a unit's own earlier
    result from one whose inputs have since changed (`start_unit`). Interrupted (Ctrl-C, SIGTERM),
    it stops the units it runs before it exits: none goes on unlocked, where a second runner could
    start it again.
    Returns what happened to each unit, in order.
    """
    env = {}
    if jobs > 1 and "OMP_NUM_THREADS" not in os.environ:
        env = _threads(max(1, (os.cpu_count() or 1) // jobs))
    alone = _threads(os.cpu_count() or 1)
    outcomes: dict[Path, Outcome] = {}
    pending, running, waiting_on = list(units), [], set()
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    progress = Progress(*columns, console=console, transient=False)
    with sigterm_exits(), stopped_if_interrupted(running), progress:
        task_id = progress.add_task("experiment", total=len(units))

        def settle(outcome: Outcome) -> None:
            if outcome.status == "blocked":
                console.print(f"[yellow]- {outcome.unit.name}[/] skipped: {outcome.detail}")
            outcomes[outcome.unit.workdir] = outcome
            progress.advance(task_id)

        while pending or running:
            for job in [job for job in running if job.process.poll() is not None]:
                running.remove(job)
                outcome = finish_unit(job)
                if on_finish is not None:
                    on_finish(outcome)
                settle(outcome)
            unresolved = {unit.workdir for unit in pending} | {job.unit.workdir for job in running}
            for unit in list(pending):
                # an input done on earlier inputs is to come too: its rerun clears what it left
                inputs_to_come = any(
                    n.workdir in unresolved and not n.finished((fingerprints or {}).get(n.workdir))
                    for n in unit.needs
                )
                fingerprint = (fingerprints or {}).get(unit.workdir)
                if not inputs_to_come and unit.exclusive and running and not unit.finished(fingerprint):
                    break  # nothing after it starts until it has run
                full = len(running) >= jobs or any(job.unit.exclusive for job in running)
                if inputs_to_come or (full and not unit.finished(fingerprint)):
                    continue
                started = start_unit(unit, alone if unit.exclusive else env, fingerprint)
                if isinstance(started, Running):
                    running.append(started)
                elif started.status == "busy":
                    if unit.name not in waiting_on:
                        console.print(f"[dim]waiting: {unit.name} runs in another process[/]")
                        waiting_on.add(unit.name)
                    continue
                else:
                    settle(started)
                    unresolved.discard(unit.workdir)
                pending.remove(unit)
            if running:
                lines = [f"{job.unit.name}: {last_line(job.unit.log)[:60]}" for job in running]
                progress.update(task_id, description=" | ".join(lines))
            if pending or running:
                time.sleep(1.0)
        progress.update(task_id, description="experiment")
    return [outcomes[unit.workdir] for unit in units]
