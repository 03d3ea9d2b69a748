# rdsr: sketch-based 3D modelling data, training and inference.
#
#   make                      the main job on the built-in example data (data/example)
#   make test                 all tests (Rust and the Python oracles)
#   make <stage> COLLECTION=<zip or folder> OUT=<dir>
#       stages: prep, views, sketches, render (each implies the ones before it)
#   make eval                 the inflation and sphere baselines on OUT's test split -> OUT/eval/{inflate,sphere}
#   make train-sr             SR-Net on OUT's shards (small preset) -> OUT/runs/sr
#   make train-sd             SD-Net, DM-Net and the confidence net (small preset, frozen SR-Net) -> OUT/runs/sd
#   make reconstruct          train-sd, then the learned model, the inflation and the sphere on OUT's test split -> OUT/eval/
#   make fourleg PSB=<MeshsegBenchmark-1.0.zip>   the four-legs model, trained and evaluated
#   make test-wgpu            training on wgpu against flex (a Vulkan driver; not in make test)
#   make bench | fuzz | fetch-psb | clean
#
# Each stage has one target per object (see mk/objects.mk), so `make -j2`
# runs two objects at a time and an interrupted run resumes where it stopped.

COLLECTION ?= data/example
OUT ?= build
CONFIG ?= configs/prep.toml
# The sketch stage's configuration (lines, thresholds, rasterisation).
NPR_CONFIG ?= configs/npr.toml
# KEEP_GOING=1: exit 0 even when some objects failed (they are still reported).
KEEP_GOING ?=
CARGO ?= cargo
BIN := target/release
PYTHON ?= python3
VENV := .venv
VENV_BENCH := .venv-bench
# SR-Net training preset of `make train-sr` (configs/sr-paper.toml: the paper's sizes).
SR_CONFIG ?= configs/sr-small.toml
# Mesh generator preset and ablation variant of `make train-sd`
# (configs/sd-paper.toml with SR_CONFIG=configs/sr-paper.toml: the paper's sizes;
# SD_VARIANT: baseline, conf, srnet, nd or full; SD_FLAGS e.g. --categories fourleg).
SD_CONFIG ?= configs/sd-small.toml
SD_VARIANT ?= full
SD_FLAGS ?=
FUZZ_SECONDS ?= 60
# Extra flags of `make eval` / `make eval-inflate` / `make eval-sphere`
# (e.g. EVAL_FLAGS="--save-meshes --categories fourleg --levels 0").
EVAL_FLAGS ?=
EVAL_SPLIT ?= test

export COLLECTION OUT CONFIG NPR_CONFIG BIN

KEEP := $(if $(KEEP_GOING),--keep-going,)
BINS := $(BIN)/rdsr-prep $(BIN)/rdsr-views $(BIN)/rdsr-npr $(BIN)/rdsr-render $(BIN)/rdsr-preview $(BIN)/rdsr-eval $(BIN)/rdsr-infer $(BIN)/rdsr-train

.PHONY: fourleg all preview eval eval-inflate eval-sphere prep views sketches render prep-objects views-objects sketches-objects render-objects bins train-bin train-sr train-sd reconstruct test test-rust test-python bench bench-train bench-soft bench-sd bench-fit bench-serve fuzz fetch-psb zoo clean venv

# The main job: the shards, their contact sheet, and the inflation
# baseline's evaluation on the test split (OUT/eval/inflate/report.md).
all: preview eval-inflate

# A contact sheet of the shards (one row per object) to look at before training.
preview: render
	$(BIN)/rdsr-preview --all --out-dir "$(OUT)" --out "$(OUT)/preview.png"

# --- evaluation --------------------------------------------------------------

# Every sample of the split reconstructed by a non-learned baseline and
# compared with its ground-truth level mesh: samples.csv, report.md, plots
# and a gallery in OUT/eval/<method>. A failed sample is listed (failed.csv)
# and fails the target after the others are done.
eval: eval-inflate eval-sphere

eval-inflate: render
	$(BIN)/rdsr-eval --shards "$(OUT)/shards" --split $(EVAL_SPLIT) --method inflate --out "$(OUT)/eval/inflate" $(EVAL_FLAGS)

eval-sphere: render
	$(BIN)/rdsr-eval --shards "$(OUT)/shards" --split $(EVAL_SPLIT) --method sphere --out "$(OUT)/eval/sphere" $(EVAL_FLAGS)

# The learned path end to end: SR-Net and the mesh generator (CPU presets),
# then SD-Net + DM-Net against the inflation and the sphere on the split.
reconstruct: train-sd eval-inflate eval-sphere
	$(BIN)/rdsr-eval --shards "$(OUT)/shards" --split $(EVAL_SPLIT) --method sdnet --model "$(OUT)/runs/sd" --out "$(OUT)/eval/sdnet" $(EVAL_FLAGS)
	@echo "method  $$(grep -m1 '^| category' $(OUT)/eval/sdnet/report.md)"
	@for m in sdnet inflate sphere; do echo "$$m  $$(grep -m1 '^| all' $(OUT)/eval/$$m/report.md)"; done

# Every binary in one cargo invocation, so that the trainer and the other
# binaries share one feature set and one build of Burn (built separately,
# rdsr-train and rdsr-infer each recompiled gemm, burn-flex and the Burn
# crates above them).
bins:
	$(CARGO) build --release --locked -p rdsr-prep -p rdsr-npr -p rdsr-infer -p rdsr-train

$(BINS): bins

# List the collection (objects, split, per-object make rules), then run the
# per-object targets in a sub-make that shares this make's job slots.
$(OUT)/objects.mk: bins FORCE
	$(BIN)/rdsr-prep list --collection "$(COLLECTION)" --out "$(OUT)" --config "$(CONFIG)"

FORCE:

# A stage's summary fails the build when objects failed (unless KEEP_GOING=1);
# the stages after it still run on the objects that succeeded.
prep: prep-objects
	$(BIN)/rdsr-prep summary --out "$(OUT)" $(KEEP)

views: prep-objects views-objects
	$(BIN)/rdsr-views summary --out "$(OUT)" $(KEEP)

prep-objects: $(OUT)/objects.mk
	+@$(MAKE) --no-print-directory -f mk/objects.mk prep-objects
	@$(BIN)/rdsr-prep summary --out "$(OUT)" --keep-going

views-objects: prep-objects
	+@$(MAKE) --no-print-directory -f mk/objects.mk views-objects
	@$(BIN)/rdsr-views summary --out "$(OUT)" --keep-going > /dev/null

sketches: sketches-objects
	$(BIN)/rdsr-npr summary --out "$(OUT)" $(KEEP)

sketches-objects: views-objects
	+@$(MAKE) --no-print-directory -f mk/objects.mk sketches-objects
	@$(BIN)/rdsr-npr summary --out "$(OUT)" --keep-going > /dev/null

render: sketches-objects
	+@$(MAKE) --no-print-directory -f mk/objects.mk render-objects
	$(BIN)/rdsr-render manifest --out "$(OUT)" --config "$(CONFIG)"
	$(BIN)/rdsr-render summary --out "$(OUT)" $(KEEP)

# --- training ----------------------------------------------------------------

train-bin: bins

# SR-Net on the shards of OUT into OUT/runs/sr (config, metrics.csv, loss.png,
# checkpoints). An interrupted run resumes from its newest checkpoint; a
# finished one only prints its summary (delete OUT/runs/sr to train anew).
train-sr: render train-bin
	$(BIN)/rdsr-train sr --config "$(SR_CONFIG)" --shards "$(OUT)/shards" --out "$(OUT)/runs/sr" --resume

# The mesh generator on the shards of OUT into OUT/runs/sd, through the soft
# renderer and the frozen SR-Net of OUT/runs/sr (trained first, at the same
# resolution). Resumes like train-sr.
train-sd: train-sr
	$(BIN)/rdsr-train sd --config "$(SD_CONFIG)" --shards "$(OUT)/shards" --sr "$(OUT)/runs/sr" --out "$(OUT)/runs/sd" --variant $(SD_VARIANT) --resume $(SD_FLAGS)

# The four-legs model at CPU scale (about 2 hours on 2 cores, and about 2
# more for the ablation): the Princeton four-legs shards, SR-Net and the
# mesh generator with their four-legs presets, then the sphere, the
# inflation (plain and refined) and the learned model (plain and refined)
# on the test split -> tests/bench/results/fourleg.md, the refinement steps
# curve -> tests/bench/results/refine.md, the model shipped as
# models/fourleg-cpu (work folder /tmp/fourleg; SHIP= to keep the shipped
# one), and the five variants at ABLATION_STEPS=800 steps each ->
# tests/bench/results/ablation.md (ABLATION_STEPS=0 skips it).
PSB ?= ../shared/data/MeshsegBenchmark-1.0.zip
ABLATION_STEPS ?= 800
fourleg: bins
	ABLATION_STEPS=$(ABLATION_STEPS) tests/bench/fourleg.sh "$(PSB)"

# --- GPU check ---------------------------------------------------------------

# What scripts/gpu/check.sh needs on a GPU machine without Rust or network,
# into target/gpu-bundle (under 64 MiB, docs/gpu-check.md): the wgpu builds of
# rdsr-train and rdsr-infer (in target/gpu-build, a target folder of their
# own), example shards, 20 sketches and Debian's Vulkan loader. gpu-check runs
# the check (on a machine without a GPU it stops at once, exit 2).
.PHONY: gpu-bundle gpu-check
gpu-bundle:
	scripts/gpu/bundle.sh target/gpu-bundle

gpu-check:
	bash scripts/gpu/check.sh target/gpu-bundle target/gpu-check

# --- tests -------------------------------------------------------------------

$(VENV)/.done: tests/requirements.txt
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --upgrade pip
	$(VENV)/bin/pip install --quiet --no-compile -r tests/requirements.txt
	touch $@

venv: $(VENV)/.done

# The Rust tests and the Python oracles side by side (the oracles' venv and
# the binaries first): neither keeps both cores busy alone (about 1.4 of 2
# one after the other). Each one's output is printed whole when it ends
# (--output-sync=target), so the two logs do not interleave.
test:
	@echo "make test: the Rust tests and the Python oracles run side by side; each prints its log when it ends"
	+$(MAKE) --no-print-directory -j2 --output-sync=target test-rust test-python

# MAKEFLAGS cleared: under `make -j2 test` cargo would find make's jobserver
# variables without its file descriptors (and warn); it schedules its own jobs.
test-rust:
	MAKEFLAGS= $(CARGO) test --release --locked --workspace

test-python: bins $(VENV)/.done
	$(VENV)/bin/python -m pytest -q --durations=8 tests/oracle

# 3 SR-Net and 2 mesh-generator steps of the small presets on wgpu against
# flex, every step's loss within 1e-4 (train/tests/it/wgpu.rs): on a GPU, or
# on Mesa's software Vulkan driver (Debian's mesa-vulkan-drivers) without
# one. Builds rdsr-train's tests with the wgpu feature (about 17 minutes of
# 2 cores the first time, for CubeCL and wgpu); not part of `make test` yet.
# The training test fails today (gradients 4.3e-3 apart, docs/gpu-check.md).
.PHONY: test-wgpu
test-wgpu:
	MAKEFLAGS= $(CARGO) test --release --locked -p rdsr-train --features wgpu --test it wgpu:: -- --nocapture

# scripts/slurm/build-dataset.sh on a real one-node Slurm started here
# (slurmctld, slurmd, munged; apt-installs slurm-wlm and munge when missing;
# needs root): data/example in 3 array tasks, a malformed mesh, a task killed
# and resubmitted, each against make render's bytes (docs/slurm.md).
.PHONY: test-slurm
test-slurm: bins
	tests/slurm/test.sh

# Writes tests/bench/results/{prep,render,npr,train,softras,sd,fit}.md (about 70 minutes on
# 2 cores; run it on an otherwise idle machine: the figures are wall-clock).
# The NPR benchmark installs Debian's blender (Freestyle) when it is missing.
bench: bins $(VENV)/.done
	$(VENV)/bin/python tests/bench/prep_bench.py
	$(VENV)/bin/python tests/bench/render_bench.py
	$(VENV)/bin/python tests/bench/npr_bench.py
	+$(MAKE) --no-print-directory bench-train
	+$(MAKE) --no-print-directory bench-soft
	+$(MAKE) --no-print-directory bench-sd
	+$(MAKE) --no-print-directory bench-fit
	+$(MAKE) --no-print-directory bench-serve
	+$(MAKE) --no-print-directory bench-parallel

# Step time of `rdsr-train sr --devices 1` and `--devices 2` on the example
# shards -> tests/bench/results/parallel.md (about 3 minutes).
.PHONY: bench-parallel
bench-parallel: render train-bin
	tests/bench/parallel.sh

# `rdsr-infer serve` under a bounded load on loopback (300 requests from 8
# clients, the inflation and the shipped model) -> tests/bench/results/serve.md.
bench-serve: bins $(VENV)/.done
	$(VENV)/bin/python tests/bench/serve_load.py

# `rdsr-train fit` on one view of each psb-sample object, antialiased outline
# against SoftRas' union, measured on the hard silhouettes -> tests/bench/results/fit.md.
bench-fit: bins
	tests/bench/fit_psb.sh

# The PyTorch side of the training benchmark lives in its own venv (torch
# with its libraries is several GB; the tests do not need it).
$(VENV_BENCH)/.done: tests/bench/requirements-train.txt
	$(PYTHON) -m venv $(VENV_BENCH)
	$(VENV_BENCH)/bin/pip install --quiet --upgrade pip
	$(VENV_BENCH)/bin/pip install --quiet --no-compile -r tests/bench/requirements-train.txt
	touch $@

# SR-Net step and inference times in Burn and PyTorch, data pipeline samples/s.
bench-train: render train-bin $(VENV_BENCH)/.done
	$(VENV_BENCH)/bin/python tests/bench/train_bench.py --shards "$(OUT)/shards"

# Soft silhouettes (npr/) against the dense PyTorch reference and PyTorch3D's
# published CPU figures -> tests/bench/results/softras.md.
bench-soft: bins $(VENV_BENCH)/.done
	$(VENV_BENCH)/bin/python tests/bench/soft_bench.py

# The mesh generator's step (SD-Net + DM-Net + confidence net) in Burn and a
# PyTorch peer, small preset and paper size -> tests/bench/results/sd.md
# (10-20 minutes on 2 cores, most of it the paper size).
bench-sd: train-bin $(VENV_BENCH)/.done
	$(VENV_BENCH)/bin/python tests/bench/sd_bench.py

# Random and mutated OFF/PLY/OBJ input for FUZZ_SECONDS (cargo-fuzz needs a
# nightly toolchain; this runs on stable). A panic prints the seed to replay.
fuzz:
	FUZZ_SECONDS=$(FUZZ_SECONDS) $(CARGO) test --release --locked -p rdsr-formats --test it fuzz_readers:: -- --ignored --nocapture
	FUZZ_SECONDS=$(FUZZ_SECONDS) $(CARGO) test --release --locked -p rdsr-infer --test it fuzz_images:: -- --ignored --nocapture

# Regenerate the built-in example meshes (they are committed).
zoo:
	$(CARGO) run --release --locked -p rdsr-data --bin rdsr-zoo -- --out data/example

# The full Princeton Segmentation Benchmark from its official address.
PSB_URL ?= https://segeval.cs.princeton.edu/public/MeshsegBenchmark-1.0.zip
# The official archive also holds the segmentations; what we verify is every mesh in it.
fetch-psb: data/MeshsegBenchmark-1.0.zip

data/MeshsegBenchmark-1.0.zip:
	curl -fL --retry 3 -o $@.part "$(PSB_URL)"
	$(PYTHON) data/verify_psb.py $@.part data/psb-meshes.sha256
	mv $@.part $@

clean:
	rm -rf "$(OUT)"
