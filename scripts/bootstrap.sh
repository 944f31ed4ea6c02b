#!/usr/bin/env bash
# Create a venv with a Python >= 3.12 (PATH first, then pyenv) and install the project into it.
# Idempotent: reinstalls only when pyproject.toml is newer than the last install.
# `bootstrap.sh --which-python` prints the interpreter it would use and exits.
# Environment: VENV (default .venv); LEROBOT_VERSION pins LeRobot (default: the newest release that
# pyproject.toml admits), e.g. `VENV=.venv-lerobot-0.6 LEROBOT_VERSION=0.6.1 bash scripts/bootstrap.sh`.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
LEROBOT_VERSION=${LEROBOT_VERSION:-}
STAMP=$VENV/.installed

python_ok() {  # $1: interpreter; true if it runs and is >= 3.12
  "$1" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else 1)' >/dev/null 2>&1
}

find_python() {
  # 3.12 first (LeRobot's tested version, wheels for every dependency), then newer ones;
  # for each minor version, PATH before pyenv.
  local minor candidate version
  for minor in 12 13 14; do
    candidate=$(command -v "python3.$minor" 2>/dev/null) && python_ok "$candidate" && { echo "$candidate"; return 0; }
    if command -v pyenv >/dev/null 2>&1; then
      for version in $(pyenv versions --bare 2>/dev/null | grep -E "^3\.$minor(\.|$)" | sort -rV); do
        candidate="$(pyenv prefix "$version" 2>/dev/null)/bin/python3.$minor"
        [ -x "$candidate" ] && python_ok "$candidate" && { echo "$candidate"; return 0; }
      done
    fi
  done
  candidate=$(command -v python3 2>/dev/null) && python_ok "$candidate" && { echo "$candidate"; return 0; }
  return 1
}

no_python() {
  echo "error: lerobot-hop needs Python >= 3.12 (LeRobot 0.6 and 0.7 require it), and none was found" >&2
  echo "       on PATH (python3.12, python3.13, python3.14, python3) or through pyenv. Install one," >&2
  echo "       e.g. 'pyenv install 3.12' or your distribution's python3.12 package, then rerun." >&2
  exit 1
}

if [ "${1:-}" = "--which-python" ]; then
  find_python || no_python
  exit 0
fi

if [ ! -x "$VENV/bin/python" ]; then
  PY=$(find_python) || no_python
  echo ">> creating $VENV with $PY ($("$PY" --version))"
  "$PY" -m venv "$VENV"
fi

if [ ! -f "$STAMP" ] || [ pyproject.toml -nt "$STAMP" ] || [ "$(cat "$STAMP")" != "lerobot $LEROBOT_VERSION" ]; then
  PIN=()
  [ -n "$LEROBOT_VERSION" ] && PIN=("lerobot[training,diffusion,evaluation,dataset-viz]==$LEROBOT_VERSION")
  echo ">> installing lerobot-hop ${PIN[*]:-and the newest LeRobot it admits} into $VENV (first time: a few minutes)"
  "$VENV/bin/python" -m pip install --quiet --upgrade pip
  "$VENV/bin/python" -m pip install --quiet -e ".[dev]" "${PIN[@]}"
  echo "lerobot $LEROBOT_VERSION" > "$STAMP"
fi
