# Per-object targets of the pipeline stages, run by the top-level Makefile
# after `rdsr-prep list` has written $(OUT)/objects.mk (the object list and
# each object's source dependency). Failures do not stop the others: they
# are recorded under $(OUT)/failed/<stage>/ and reported by the summary.

include $(OUT)/objects.mk

PREP_TARGETS := $(OBJECTS:%=$(OUT)/prep/%/meta.json)
VIEWS_TARGETS := $(OBJECTS:%=$(OUT)/views/%.json)
RUN_FLAGS := --out "$(OUT)" --config "$(CONFIG)" --keep-going --no-summary --quiet --threads 1

.PHONY: prep-objects views-objects
prep-objects: $(PREP_TARGETS)
views-objects: $(VIEWS_TARGETS)

$(OUT)/prep/%/meta.json: $(CONFIG)
	@$(BIN)/rdsr-prep run --collection "$(COLLECTION)" $(RUN_FLAGS) --object $*

$(OUT)/views/%.json: $(OUT)/prep/%/meta.json $(CONFIG)
	@$(BIN)/rdsr-views run $(RUN_FLAGS) --object $*
