#!/usr/bin/env bash
# `make gpu-bundle`: builds, on this machine, everything scripts/gpu/check.sh
# needs on a GPU machine that has no Rust toolchain and no network, into one
# folder (default target/gpu-bundle, ignored by git) of at most 64 MiB, the
# most a device run carries beside the working tree:
#
#   bin/       rdsr-train and rdsr-infer, release, with the GPU features
#              (GPU_FEATURES, default "wgpu"; "wgpu,cuda" adds CubeCL's CUDA
#              runtime, whose build downloads an LLVM: not offline), stripped
#              and xz-compressed (about 77 MB each stripped, 13 MB each in xz;
#              check.sh unpacks them), SHA256SUMS of the unpacked ones
#   lib/       Debian's Vulkan loader and GL dispatch libraries (libvulkan1,
#              libegl1, libglvnd0) for wgpu; NVIDIA's ICD comes with the driver
#   glibc/     this machine's glibc loader and libraries, used by check.sh only
#              when the GPU machine's glibc is older than the binaries need
#   shards/    four train shards and one val shard of the example data
#              (data/example rendered by `make render`), with their manifest
#   prep/      the val object's level meshes (the mesh generator's validation)
#   sketches/  20 drawings (4 front-level views of each example test object)
#   configs/   the paper presets with validation cut to the end of the run
#   torch/     the paper presets as JSON and the template OBJ for the PyTorch peers
#   BUNDLE.txt what was built from which commit, the package versions, every
#              file's size and SHA-256
#
# Usage: scripts/gpu/bundle.sh [BUNDLE]. The build goes into target/gpu-build
# (GPU_BUILD_DIR), a target folder of its own so that it never waits for the
# cargo lock of target/; the shards are rendered into target/gpu-build/render.
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
BUNDLE=${1:-target/gpu-bundle}
BUILD=${GPU_BUILD_DIR:-target/gpu-build}
FEATURES=${GPU_FEATURES:-wgpu}
LIMIT=$((64 * 1024 * 1024))
PYTHON=${PYTHON:-python3}
CARGO=${CARGO:-cargo}
say() { echo "gpu-bundle: $*" >&2; }

# --- 1. the binaries ---------------------------------------------------------
feat=()
for f in ${FEATURES//,/ }; do feat+=("rdsr-train/$f" "rdsr-infer/$f"); done
feat_list=$(IFS=,; echo "${feat[*]}")
if [[ ,$FEATURES, == *,cuda,* ]] && [ -z "${CUDARC_CUDA_VERSION:-}" ]; then
  # cudarc reads the CUDA version from nvcc at build time; without a toolkit
  # it is given here. It loads libcuda and libnvrtc when the program runs, so
  # the build needs no CUDA: 12.8's API, which 12.x and 13.x drivers serve.
  export CUDARC_CUDA_VERSION=12080
fi
say "building rdsr-prep, rdsr-npr, rdsr-train, rdsr-infer (features $feat_list) in $BUILD"
t0=$(date +%s)
# MAKEFLAGS cleared: under make, cargo would find make's jobserver variables.
MAKEFLAGS= CARGO_TARGET_DIR="$BUILD" "$CARGO" build --release --locked \
  -p rdsr-prep -p rdsr-npr -p rdsr-train -p rdsr-infer --features "$feat_list"
build_s=$(( $(date +%s) - t0 ))
REL=$BUILD/release

# --- 2. the shards: the example data rendered with this build ------------------
RENDER=$BUILD/render
say "rendering data/example into $RENDER (make render; a second run only checks it)"
# CARGO=true: `make render` asks for `make bins`, which is the build above.
# MAKEFLAGS cleared: this make is not the sub-make of `make gpu-bundle`'s.
MAKEFLAGS= "${MAKE:-make}" --no-print-directory -j2 render COLLECTION=data/example OUT="$RENDER" BIN="$REL" CARGO=true >&2

rm -rf "$BUNDLE"
mkdir -p "$BUNDLE"/{bin,lib,glibc,shards,sketches,configs,torch}
"$PYTHON" - "$RENDER/shards" "$BUNDLE" <<'EOF'
# Four train shards and one val shard (fourleg's) with a manifest of their
# own; 20 sketches from the test shards. 4 x 108 train samples make whole
# epochs at both presets' batch sizes (27 steps of 16, 36 of 12).
import hashlib, json, sys, tarfile
from pathlib import Path

src, bundle = Path(sys.argv[1]), Path(sys.argv[2])
m = json.loads((src / "manifest.json").read_text())
every = m["shards"]
train = [s for s in every if s["split"] == "train"][:4]
vals = [s for s in every if s["split"] == "val"]
val = [s for s in vals if s["category"] == "fourleg"][:1] or vals[:1]
if len(train) < 4 or not val:
    sys.exit(f"{src}: expected 4 train shards and a val shard, found {len(train)} and {len(val)}")
keep = train + val
for s in keep:
    data = (src / s["path"]).read_bytes()
    if hashlib.sha256(data).hexdigest() != s["sha256"]:
        sys.exit(f"{src / s['path']}: SHA-256 does not match the manifest")
    out = bundle / "shards" / s["path"]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(data)
# The val objects' level meshes: the mesh generator's validation reads them
# from the shards folder's parent (prep/<object>/level<k>.ply).
for s in val:
    for f in sorted((src.parent / "prep" / s["object"]).glob("level*.ply")):
        out = bundle / "prep" / s["object"] / f.name
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(f.read_bytes())
m["shards"] = keep
m["samples"] = {split: sum(s["samples"] for s in keep if s["split"] == split) for split in ("train", "val")}
(bundle / "shards" / "manifest.json").write_text(json.dumps(m, indent=2) + "\n")
tests = [s for s in every if s["split"] == "test"]
n = 0
for s in tests:
    with tarfile.open(src / s["path"]) as tf:
        names = sorted(x for x in tf.getnames() if x.endswith(".sketch.png") and "_l0_" in x)
        for name in names[:: max(1, len(names) // 4)][:4]:
            key = name[: -len(".sketch.png")]
            (bundle / "sketches" / f"{key}.png").write_bytes(tf.extractfile(name).read())
            n += 1
if n != 20:
    sys.exit(f"expected 20 sketches from {len(tests)} test shards, got {n}")
print(f"shards: train {[s['object'] for s in train]} ({m['samples']['train']} samples), "
      f"val {[s['object'] for s in val]} ({m['samples']['val']}); {n} sketches", file=sys.stderr)
EOF

# --- 3. configs: the paper presets, validated once at the end on 24 samples ----
"$PYTHON" - "$BUNDLE" <<'EOF'
# The presets' validation runs every epoch over the whole val split; the check
# runs 50 steps, so it validates once, after the last step, on 24 samples
# (validate_every = 0: only at the end). Nothing else differs from configs/.
import json, re, sys, tomllib
from pathlib import Path

bundle = Path(sys.argv[1])
for name in ("sr-paper", "sd-paper"):
    text = Path(f"configs/{name}.toml").read_text()
    for key, value in (("validate_every", "0"), ("val_max_samples", "24")):
        text, k = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value}", text)
        if k != 1:
            sys.exit(f"configs/{name}.toml: expected one `{key} =` line, found {k}")
    head = (f"# configs/{name}.toml for scripts/gpu/check.sh (written by scripts/gpu/bundle.sh):\n"
            "# validate_every = 0 and val_max_samples = 24, nothing else changed.\n")
    (bundle / "configs" / f"{name}-check.toml").write_text(head + text)
    assert tomllib.loads(text)["train"]["validate_every"] == 0
    # The PyTorch peers read their sizes from these (tomllib needs Python 3.11).
    (bundle / "torch" / f"{name}.json").write_text(json.dumps(tomllib.loads(Path(f"configs/{name}.toml").read_text()), indent=1))
EOF
level=$("$PYTHON" -c 'import tomllib;m=tomllib.load(open("configs/sd-paper.toml","rb"))["model"];print(m["template_level"], m["template_radius"])')
"$REL/rdsr-train" template --level "${level% *}" --radius "${level#* }" --out "$BUNDLE/torch/template.obj"

# --- 4. the binaries, stripped and compressed ---------------------------------
STRIP=$BUILD/stripped
mkdir -p "$STRIP"
for b in rdsr-train rdsr-infer; do
  cp "$REL/$b" "$STRIP/$b"
  strip --strip-all "$STRIP/$b"
  "$STRIP/$b" --version >/dev/null
  say "xz $b ($(du -m "$STRIP/$b" | cut -f1) MB stripped)"
  xz -T2 -6 -c "$STRIP/$b" > "$BUNDLE/bin/$b.xz"
done
(cd "$STRIP" && sha256sum rdsr-train rdsr-infer) > "$BUNDLE/bin/SHA256SUMS"

# --- 5. Vulkan loader and GL dispatch (wgpu), from Debian ----------------------
DEBS=$BUILD/debs
mkdir -p "$DEBS"
for p in libvulkan1 libegl1 libglvnd0; do
  if ! ls "$DEBS/${p}"_*.deb >/dev/null 2>&1; then
    say "apt-get download $p"
    (cd "$DEBS" && apt-get download -q -o APT::Sandbox::User=root "$p" >&2)
  fi
done
rm -rf "$DEBS/root"
for d in "$DEBS"/*.deb; do dpkg-deb -x "$d" "$DEBS/root"; done
# The sonames (libvulkan.so.1, libEGL.so.1, libGLdispatch.so.0, ...) as plain files.
for f in "$DEBS"/root/usr/lib/x86_64-linux-gnu/*.so.[0-9]; do cp -L "$f" "$BUNDLE/lib/"; done
for d in "$DEBS"/*.deb; do dpkg-deb -f "$d" Package Version | awk '{print $2}' | paste -sd' '; done > "$BUNDLE/lib/VERSIONS"
[ -f "$BUNDLE/lib/libvulkan.so.1" ] || { say "libvulkan.so.1 missing from libvulkan1"; exit 1; }

# --- 6. glibc, for a GPU machine whose own is older than the binaries need -----
need=$(objdump -T "$STRIP/rdsr-train" "$STRIP/rdsr-infer" | grep -o 'GLIBC_[0-9.]*' | sort -Vu | tail -1)
echo "${need#GLIBC_}" > "$BUNDLE/glibc/NEEDS"
cp -L /lib64/ld-linux-x86-64.so.2 "$BUNDLE/glibc/"
for so in $( (ldd "$STRIP/rdsr-train"; ldd "$STRIP/rdsr-infer") | awk '/=> \//{print $3}' | sort -u); do
  cp -L "$so" "$BUNDLE/glibc/"
done
# What the driver's libraries pull in besides (libdl, libpthread, librt: stubs since 2.34).
for so in libdl.so.2 libpthread.so.0 librt.so.1; do
  [ -e "/lib/x86_64-linux-gnu/$so" ] && cp -L "/lib/x86_64-linux-gnu/$so" "$BUNDLE/glibc/"
done
dpkg-query -W -f='${Package} ${Version}\n' libc6 libgcc-s1 > "$BUNDLE/glibc/VERSIONS"

# --- 7. the record, the size ---------------------------------------------------
rev=$(git rev-parse HEAD)
dirty=$(git status --porcelain --untracked-files=no | wc -l)
{
  echo "rdsr GPU bundle, written by scripts/gpu/bundle.sh on $(date -u '+%Y-%m-%d %H:%M UTC')"
  echo "commit: $rev$( [ "$dirty" -gt 0 ] && echo " (+$dirty changed tracked paths)")"
  echo "features: $FEATURES (cargo: $feat_list)${CUDARC_CUDA_VERSION:+; CUDARC_CUDA_VERSION=$CUDARC_CUDA_VERSION}"
  echo "rustc: $(rustc --version)"
  echo "build: ${build_s} s for cargo build in $BUILD (0 when it was up to date)"
  echo "built on: $(. /etc/os-release; echo "$PRETTY_NAME"), glibc $(ldd --version | head -1 | awk '{print $NF}'); the binaries need glibc >= $(cat "$BUNDLE/glibc/NEEDS")"
  echo "vulkan/gl packages: $(paste -sd';' "$BUNDLE/lib/VERSIONS")"
  echo "glibc packages: $(paste -sd';' "$BUNDLE/glibc/VERSIONS")"
  echo
  echo "files (bytes sha256 path):"
  (cd "$BUNDLE" && find . -type f ! -name BUNDLE.txt | sort | while read -r f; do
     printf '%10d %s %s\n' "$(stat -c %s "$f")" "$(sha256sum "$f" | cut -c1-16)" "${f#./}"; done)
} > "$BUNDLE/BUNDLE.txt"
total=$(du -sb "$BUNDLE" | cut -f1)
echo "total: $total bytes ($(awk -v b="$total" 'BEGIN{printf "%.1f", b/1048576}') MiB)" >> "$BUNDLE/BUNDLE.txt"
du -sh "$BUNDLE"/* >&2
say "$BUNDLE: $(awk -v b="$total" 'BEGIN{printf "%.1f", b/1048576}') MiB (limit 64 MiB); $(sed -n 2p "$BUNDLE/BUNDLE.txt")"
if [ "$total" -gt "$LIMIT" ]; then
  say "over the 64 MiB a device run carries"
  exit 1
fi
