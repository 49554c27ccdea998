#!/usr/bin/env bash
# Rebuilds web/vendor/ from pinned npm packages (run by hand when a version changes; the
# output is committed, so neither `cargo build` nor the dashboard needs npm or a network):
# - three.min.js: the three.js classes web/vendor/three-entry.js lists, bundled and minified
#   with esbuild (three.js 0.187 ships no minified build);
# - uPlot.iife.min.js, uPlot.min.css: uPlot's own distribution files.
set -euo pipefail
cd "$(dirname "$0")/.."
THREE=0.187.0
UPLOT=1.6.32
ESBUILD=0.28.2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
(cd "$work" && npm init -y >/dev/null && npm install --silent --no-audit --no-fund "three@$THREE" "uplot@$UPLOT" "esbuild@$ESBUILD")
cp web/vendor/three-entry.js "$work/entry.js"
"$work/node_modules/.bin/esbuild" "$work/entry.js" --bundle --format=esm --minify --legal-comments=inline \
  --outfile=web/vendor/three.min.js
cp "$work/node_modules/uplot/dist/uPlot.iife.min.js" "$work/node_modules/uplot/dist/uPlot.min.css" web/vendor/
cp "$work/node_modules/three/LICENSE" web/vendor/LICENSE-three
cp "$work/node_modules/uplot/LICENSE" web/vendor/LICENSE-uplot
printf 'three %s\nuplot %s\nesbuild %s\n' "$THREE" "$UPLOT" "$ESBUILD" > web/vendor/VERSIONS
ls -l web/vendor
