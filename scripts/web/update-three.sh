#!/usr/bin/env bash
# Vendors three.js from the npm registry into infer/web/vendor/three (the
# files `rdsr-infer serve`'s page imports, with the license), at the version
# given (default: the one vendored now). The files are compiled into the
# binary (infer/src/serve/page.rs); no CDN is used at run time.
#   scripts/web/update-three.sh 0.187.0
set -euo pipefail
cd "$(dirname "$0")/../.."
dest=infer/web/vendor/three
version=${1:-$(python3 -c 'import json; print(json.load(open("'$dest'/package.json"))["version"])')}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
(cd "$work" && npm pack --silent "three@$version" >/dev/null && tar xzf "three-$version.tgz")
files=(LICENSE build/three.module.js build/three.core.js
  examples/jsm/controls/OrbitControls.js examples/jsm/loaders/GLTFLoader.js
  examples/jsm/utils/BufferGeometryUtils.js examples/jsm/utils/SkeletonUtils.js)
rm -rf "$dest.new"
for f in "${files[@]}"; do
  mkdir -p "$dest.new/$(dirname "$f")"
  cp "$work/package/$f" "$dest.new/$f"
done
python3 - "$work/package/package.json" "$dest.new/package.json" <<'PY'
import json, sys
p = json.load(open(sys.argv[1]))
json.dump({k: p[k] for k in ("name", "version", "license", "homepage")}, open(sys.argv[2], "w"), indent=2)
open(sys.argv[2], "a").write("\n")
PY
rm -rf "$dest" && mv "$dest.new" "$dest"
echo "three $version vendored into $dest ($(du -sh "$dest" | cut -f1)); rebuild rdsr-infer to embed it"
