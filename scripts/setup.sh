#!/usr/bin/env bash
# One-time set-up on a fresh Debian machine: system libraries for headless rendering and the
# fuzzylite CLI (the .fis cross-check), a virtual environment in .venv with the exact versions
# of requirements.lock, and the package itself (editable).
# Safe to run again: it skips what is already there, and reinstalls when the lock changed.
set -euo pipefail
cd "$(dirname "$0")/.."

DEB_PACKAGES=(libegl1 libegl-mesa0 libgbm1 libgl1-mesa-dri libosmesa6 fuzzylite)
missing=()
for p in "${DEB_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  SUDO=()
  [[ $(id -u) -eq 0 ]] || SUDO=(sudo)
  "${SUDO[@]}" apt-get update -qq
  "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive \
    apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

PYTHON=${PYTHON:-python3}
if [[ ! -x .venv/bin/python ]]; then
  "$PYTHON" -m venv .venv
fi
# the lock is made for CPython 3.11 on x86-64 Linux (see README: "Versions")
stamp=.venv/.requirements.lock.sha256
want=$(sha256sum requirements.lock | cut -d' ' -f1)
if [[ ! -f $stamp || $(cat "$stamp") != "$want" ]]; then
  # --no-deps: the lock is the whole closure, so pip installs exactly it and never asks the
  # index for a newer release (a dependency's extra, e.g. textual's markdown-it-py[linkify],
  # made pip fetch the newest markdown-it-py and refuse it as unpinned); pip check proves the
  # lock complete
  .venv/bin/python -m pip install -q --disable-pip-version-check --require-hashes --no-deps \
    -r requirements.lock
  .venv/bin/python -m pip check --disable-pip-version-check
  echo "$want" > "$stamp"
fi
.venv/bin/python -m pip install -q --disable-pip-version-check --no-deps -e .
echo "set-up done: .venv ready (versions from requirements.lock)"
