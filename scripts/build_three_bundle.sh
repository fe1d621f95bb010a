#!/usr/bin/env bash
# Rebuilds src/flexspace/io/viewer_assets/three.viewer.min.js, the part of three.js (MIT, LICENSE in
# three-LICENSE beside it) that the viewer page (src/flexspace/io/viewer.py) uses, as one minified
# classic script defining the global THREE (inlined into the page: works offline from file://).
# Made from three 0.187.0 and esbuild 0.28.2 from the npm registry. Not run by the build or tests.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
work="$(mktemp -d)"
cd "$work"
npm init -y >/dev/null
npm install --no-audit --no-fund three@0.187.0 esbuild@0.28.2 >/dev/null
cp "$here/scripts/three-viewer-entry.js" entry.js
./node_modules/.bin/esbuild entry.js --bundle --minify --format=iife --global-name=THREE --legal-comments=inline \
  --outfile="$here/src/flexspace/io/viewer_assets/three.viewer.min.js"
cp node_modules/three/LICENSE "$here/src/flexspace/io/viewer_assets/three-LICENSE"
rm -rf "$work"
