"""scripts/bootstrap.sh finds Python >= 3.12 on PATH, then through pyenv, or says clearly there is none."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "bootstrap.sh"
TOOLS = ("bash", "dirname", "grep", "sort")  # what the lookup itself runs
VERSION = f"{sys.version_info.major}.{sys.version_info.minor}"
REAL_PYTHON = Path(sys.base_prefix) / "bin" / f"python{VERSION}"


@pytest.fixture
def bin_dir(tmp_path: Path) -> Path:
    """A PATH holding only the shell tools, so no Python of this machine leaks in."""
    directory = tmp_path / "bin"
    directory.mkdir()
    for tool in TOOLS:
        (directory / tool).symlink_to(shutil.which(tool))
    return directory


def write_script(path: Path, body: str) -> None:
    path.write_text(f"#!{shutil.which('bash')}\n{body}\n")
    path.chmod(0o755)


def which_python(bin_dir: Path) -> subprocess.CompletedProcess:
    env = {"PATH": str(bin_dir), "HOME": os.environ.get("HOME", "/tmp")}
    return subprocess.run(
        [shutil.which("bash"), str(SCRIPT), "--which-python"], env=env, capture_output=True, text=True
    )


def test_no_python_is_a_clear_error(bin_dir):
    old = Path("/usr/bin/python3.11")
    if old.exists():  # an older python3 on PATH must not be taken
        (bin_dir / "python3").symlink_to(old)
    result = which_python(bin_dir)
    assert result.returncode == 1
    assert "needs Python >= 3.12" in result.stderr and "pyenv install" in result.stderr


@pytest.mark.skipif(not REAL_PYTHON.exists(), reason=f"no {REAL_PYTHON} to stand in for an install")
def test_pyenv_is_asked_when_the_path_shim_does_not_answer(bin_dir, tmp_path):
    # pyenv's shim for a version that is not selected fails; the script must ask pyenv itself
    write_script(bin_dir / f"python{VERSION}", "echo 'pyenv: version not selected' >&2; exit 127")
    prefix = REAL_PYTHON.parent.parent
    write_script(
        bin_dir / "pyenv",
        f'case "$1" in versions) echo 3.11.7; echo {VERSION}.1;; prefix) echo {prefix};; esac',
    )
    result = which_python(bin_dir)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == str(REAL_PYTHON)


@pytest.mark.skipif(not REAL_PYTHON.exists(), reason=f"no {REAL_PYTHON} to stand in for an install")
def test_a_working_python_on_path_comes_before_pyenv(bin_dir):
    (bin_dir / f"python{VERSION}").symlink_to(REAL_PYTHON)
    write_script(bin_dir / "pyenv", "echo should-not-be-asked; exit 1")
    result = which_python(bin_dir)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == str(bin_dir / f"python{VERSION}")
