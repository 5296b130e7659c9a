#!/usr/bin/env bash
# Installs the live view's independent test client (tests/live/package.json, pinned by
# package-lock.json: @foxglove/ws-protocol, ws, ajv) into $TARGET/live-client, once per
# lock file, and copies client.mjs beside it. Needs node >= 18 and npm (Debian: nodejs npm).
# Prints the directory on its last line.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
target="${CARGO_TARGET_DIR:-$here/../../target}"
dir="$target/live-client"
command -v node >/dev/null || { echo "node not found (apt-get install nodejs npm)" >&2; exit 3; }
command -v npm >/dev/null || { echo "npm not found (apt-get install npm)" >&2; exit 3; }
major="$(node -p 'process.versions.node.split(".")[0]')"
[ "$major" -ge 18 ] || { echo "node $major is too old (>= 18 needed)" >&2; exit 3; }
mkdir -p "$dir"
stamp="$(sha256sum "$here/package-lock.json" | cut -d' ' -f1)"
if [ "$(cat "$dir/.installed" 2>/dev/null || true)" != "$stamp" ] || [ ! -d "$dir/node_modules" ]; then
  cp "$here/package.json" "$here/package-lock.json" "$dir/"
  (cd "$dir" && npm ci --no-audit --no-fund --loglevel=error >&2)
  echo "$stamp" > "$dir/.installed"
fi
cp "$here/client.mjs" "$dir/"
echo "$dir"
