#!/usr/bin/env bash
# Installs the CANopen master of tests/it/canopen_peer.rs (tests/canopen/requirements.txt: the
# `canopen` package with python-can's slcan interface) into a virtual environment under
# $TARGET/canopen-venv, once per requirements file, and copies master.py beside it. Needs
# python3 >= 3.9 with the venv module (Debian: python3-venv). Prints the venv's python on its
# last line.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
target="${CARGO_TARGET_DIR:-$here/../../target}"
venv="$target/canopen-venv"
command -v python3 >/dev/null || { echo "python3 not found" >&2; exit 3; }
python3 -c 'import sys, venv; sys.exit(sys.version_info < (3, 9))' 2>/dev/null \
  || { echo "python3 >= 3.9 with the venv module needed (apt-get install python3-venv)" >&2; exit 3; }
stamp="$(sha256sum "$here/requirements.txt" | cut -d' ' -f1)"
if [ "$(cat "$venv/.installed" 2>/dev/null || true)" != "$stamp" ] || [ ! -x "$venv/bin/python" ]; then
  rm -rf "$venv"
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --disable-pip-version-check --no-deps -r "$here/requirements.txt" >&2
  echo "$stamp" > "$venv/.installed"
fi
cp "$here/master.py" "$venv/"
echo "$venv/bin/python"
