#!/usr/bin/env bash
# One-time (and idempotent) setup of mimic on a fresh Debian machine:
#   1. find a Python 3.12 interpreter (PATH, then pyenv's versions), or fail saying what is missing;
#   2. install the Debian packages mimic needs (libosmesa6 for CPU rendering, ffmpeg for video
#      decoding by torchcodec; chromium for the web-viewer test) when they are absent;
#   3. install uv if needed and create .venv from the committed uv.lock (no Python downloads).
# Re-running is cheap: a stamp records the lock file that .venv was built from.
set -euo pipefail
cd "$(dirname "$0")/.."

log() { printf 'setup: %s\n' "$*" >&2; }
die() { printf 'setup: error: %s\n' "$*" >&2; exit 1; }

find_python312() {
  local cand
  for cand in "${MIMIC_PYTHON:-}" "$(command -v python3.12 2>/dev/null || true)"; do
    if [ -n "$cand" ] && "$cand" -c 'import sys; assert sys.version_info[:2] == (3, 12)' 2>/dev/null; then
      # a virtual environment's python (e.g. this project's own .venv, activated) stands for the
      # interpreter it was made from: the stamp and `uv sync` need that one, and it has pip
      "$cand" -c 'import sys; print(getattr(sys, "_base_executable", sys.executable))'; return 0
    fi
  done
  local roots=()
  command -v pyenv >/dev/null 2>&1 && roots+=("$(pyenv root)")
  roots+=("${PYENV_ROOT:-$HOME/.pyenv}")
  for r in "${roots[@]}"; do
    for cand in "$r"/versions/3.12.*/bin/python3.12; do
      if [ -x "$cand" ] && "$cand" -c 'import sys' 2>/dev/null; then echo "$cand"; return 0; fi
    done
  done
  for cand in /usr/bin/python3.12 /usr/local/bin/python3.12; do
    [ -x "$cand" ] && { echo "$cand"; return 0; }
  done
  return 1
}

apt_install_missing() {
  local missing=()
  for pkg in "$@"; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  command -v apt-get >/dev/null 2>&1 || die "Debian packages missing (${missing[*]}) and apt-get is not available; install them by hand"
  local sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  log "installing Debian packages: ${missing[*]}"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
}

PY=$(find_python312) || die "no Python 3.12 found (looked on PATH, in pyenv's versions and /usr/bin). \
mimic needs Python 3.12 (lerobot >= 0.5 requires it): install it (e.g. 'pyenv install 3.12') or set MIMIC_PYTHON=/path/to/python3.12"

apt_install_missing libosmesa6 ffmpeg ${MIMIC_SETUP_EXTRA_APT:-}

stamp=.venv/.mimic-setup-stamp
want="$(sha256sum uv.lock pyproject.toml | sha256sum | cut -c1-16) $PY"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ] && [ -x .venv/bin/mimic ]; then
  exit 0
fi

# `uv --version`, not `command -v uv`: a pyenv shim for a uv installed under another Python version
# is on PATH but fails under the active one ("pyenv: uv: command not found").
if uv --version >/dev/null 2>&1; then UV=(uv); else
  if ! "$PY" -m uv --version >/dev/null 2>&1; then
    log "installing uv into $PY"
    "$PY" -m pip install --quiet --disable-pip-version-check uv || die "could not install uv with $PY -m pip"
  fi
  UV=("$PY" -m uv)
fi
log "creating .venv from uv.lock with $PY"
UV_PYTHON_DOWNLOADS=never "${UV[@]}" sync --frozen --compile-bytecode --python "$PY" --quiet || die "uv sync failed (see above)"
echo "$want" > "$stamp"
log "ready: $(.venv/bin/python --version) in .venv"
