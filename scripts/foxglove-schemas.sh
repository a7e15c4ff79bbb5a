#!/usr/bin/env bash
# Foxglove's published JSON Schemas (the npm package @foxglove/schemas, MIT), for the test that
# validates /sim/particles/scene against foxglove.SceneUpdate. Nothing of Foxglove's is committed:
# this writes target/foxglove-schemas/SceneUpdate.json (or into $1), which the test reads from
# $FOXGLOVE_SCHEMAS (.ci/run sets it). Needs node and npm, and the npm registry.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
out="${1:-$root/target/foxglove-schemas}"
version="2.1.0"
mkdir -p "$out"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
npm install --silent --no-audit --no-fund --prefix "$work" "@foxglove/schemas@$version" >/dev/null
node -e '
  const j = require(process.argv[1] + "/node_modules/@foxglove/schemas/jsonschema");
  const s = j.foxglove_SceneUpdate || j.SceneUpdate;
  if (!s) { console.error("no SceneUpdate in @foxglove/schemas/jsonschema"); process.exit(1); }
  require("fs").writeFileSync(process.argv[2] + "/SceneUpdate.json", JSON.stringify(s, null, 2));
' "$work" "$out"
echo "$out/SceneUpdate.json (@foxglove/schemas $version)"
