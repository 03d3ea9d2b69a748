# Per-object targets of the pipeline stages, run by the top-level Makefile
# after `rdsr-prep list` has written $(OUT)/objects.mk (the object list and
# each object's source dependency). Failures do not stop the others: they
# are recorded under $(OUT)/failed/<stage>/ and reported by the summary.

include $(OUT)/objects.mk

PREP_TARGETS := $(OBJECTS:%=$(OUT)/prep/%/meta.json)
VIEWS_TARGETS := $(OBJECTS:%=$(OUT)/views/%.json)
SKETCH_TARGETS := $(OBJECTS:%=$(OUT)/sketches/%.tar)
# SHARDS (written by `rdsr-prep list`) are $(OUT)/shards/<split>/<object>.tar.
RENDER_TARGETS := $(SHARDS)
# Each stage adds its own --config (render has none).
RUN_FLAGS := --out "$(OUT)" --keep-going --no-summary --quiet --threads 1

.PHONY: prep-objects views-objects sketches-objects render-objects
prep-objects: $(PREP_TARGETS)
views-objects: $(VIEWS_TARGETS)
sketches-objects: $(SKETCH_TARGETS)
render-objects: $(RENDER_TARGETS)

$(OUT)/prep/%/meta.json: $(CONFIG)
	@$(BIN)/rdsr-prep run --collection "$(COLLECTION)" $(RUN_FLAGS) --config "$(CONFIG)" --object $*

$(OUT)/views/%.json: $(OUT)/prep/%/meta.json $(CONFIG)
	@$(BIN)/rdsr-views run $(RUN_FLAGS) --config "$(CONFIG)" --object $*

$(OUT)/sketches/%.tar: $(OUT)/views/%.json $(NPR_CONFIG)
	@$(BIN)/rdsr-npr run $(RUN_FLAGS) --config "$(NPR_CONFIG)" --object $*

# A shard depends on its object's views and on its sketches once the NPR
# stage has written them (`make render` runs it first), so shards gain
# sketches when they appear; an object whose sketches failed still gets its
# shard, without sketches, and the sketch summary reports it.
.SECONDEXPANSION:
$(OUT)/shards/%.tar: $(OUT)/views/$$(notdir $$*).json $$(wildcard $(OUT)/sketches/$$(notdir $$*).tar)
	@$(BIN)/rdsr-render run $(RUN_FLAGS) --object $(notdir $*)
