"""Every command the README and docs/ show exists: each project entry point in their fenced command
blocks (and each console script pyproject.toml declares) answers `--help`, and each `make` target is
in the Makefile. LeRobot's own commands (lerobot-train, lerobot-eval), pip and torchrun are run by
the tests of what they train and install.
"""

from __future__ import annotations

import importlib
import re
import runpy
import shlex
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BIN = Path(sys.executable).parent
FENCE = re.compile(r"```(?:bash|sh|console|shell)?\n(.*?)```", re.S)
# the console scripts as pyproject.toml declares them (not as installed: a new one is checked before
# the package is reinstalled)
SCRIPTS = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
NOT_OURS = {"lerobot-train", "lerobot-eval", "lerobot-dataset-viz", "pip", "torchrun", "git", "cd", "export"}


def commands(page: Path) -> list[list[str]]:
    """The command lines of a page's fenced blocks (continuations joined, comments and env vars dropped)."""
    found = []
    for block in FENCE.findall(page.read_text()):
        for line in re.sub(r"\\\n\s*", " ", block).splitlines():
            line = re.sub(r"(^|\s)#.*", "", line).strip()
            tokens = shlex.split(line, posix=True) if line else []
            while tokens and (tokens[0] == "nohup" or re.fullmatch(r"[A-Z_][A-Z0-9_]*=\S*", tokens[0])):
                tokens = tokens[1:]
            if tokens:
                found.append(tokens)
    return found


def entry_point(tokens: list[str]) -> tuple[str, str] | None:
    """("module" | "path" | "script", target) for the project's programs; None for others'."""
    program = Path(tokens[0]).name
    if program.startswith("python"):
        if tokens[1:2] == ["-m"] and tokens[2].startswith("lerobot_hop"):
            return ("module", tokens[2])
        if len(tokens) > 1 and tokens[1].endswith(".py"):
            return ("path", tokens[1])
        return None
    if program.startswith("hop-"):
        return ("script", program)
    return None


SHOWN = [tokens for page in PAGES for tokens in commands(page)]
ENTRY_POINTS = sorted(
    {e for tokens in SHOWN if (e := entry_point(tokens))} | {("script", s) for s in SCRIPTS}
)


def test_the_pages_show_commands():
    assert len(ENTRY_POINTS) >= 10 and any(tokens[0] == "make" for tokens in SHOWN)


def test_every_command_is_ours_or_known():
    unknown = {
        t[0] for t in SHOWN if entry_point(t) is None and t[0] != "make" and Path(t[0]).name not in NOT_OURS
    }
    unknown -= {t[0] for t in SHOWN if Path(t[0]).name.startswith("python") and t[1:2] == ["-c"]}
    assert not unknown, f"commands shown in the docs that no test checks: {sorted(unknown)}"


@pytest.mark.filterwarnings("ignore:.*found in sys.modules:RuntimeWarning")
@pytest.mark.parametrize("kind,target", ENTRY_POINTS, ids=lambda x: str(x))
def test_every_project_command_answers_help(kind, target, monkeypatch, capsys):
    """`<command> --help` exits 0, run as its console script or `python -m` runs it (in this process,
    so the package is imported once for all of them)."""
    monkeypatch.setattr(sys, "argv", [target, "--help"])
    monkeypatch.chdir(ROOT)
    with pytest.raises(SystemExit) as exit_info:
        if kind == "module":
            runpy.run_module(target, run_name="__main__", alter_sys=True)
        elif kind == "path":
            runpy.run_path(str(ROOT / target), run_name="__main__")
        else:
            assert target in SCRIPTS, f"{target} is not a console script of pyproject.toml"
            module, function = SCRIPTS[target].split(":")
            sys.exit(getattr(importlib.import_module(module), function)())
    assert exit_info.value.code in (0, None), capsys.readouterr().err[-500:]
    assert "usage" in capsys.readouterr().out.lower()


def test_every_make_target_shown_exists():
    makefile = (ROOT / "Makefile").read_text()
    targets = {t[1] for t in SHOWN if t[0] == "make" and len(t) > 1}
    missing = {t for t in targets if not re.search(rf"^{re.escape(t)}:", makefile, re.M)}
    assert targets and not missing, missing
