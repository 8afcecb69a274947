# stitchmesh: `make` builds the default scene, `make test` runs the tests.
# Stage rules for every scene are generated from pipeline.toml into build/rules.mk.

.DELETE_ON_ERROR:
.SUFFIXES:

PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
BIN := $(VENV)/bin
INSTALLED := $(VENV)/.installed
CONFIG ?= pipeline.toml
BUILD ?= build
SCENE ?=

.PHONY: all scene scenes pictures test bench clean distclean venv help FORCE

all: scene

$(INSTALLED): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	@touch $@

venv: $(INSTALLED)

# Rules are needed only for building scenes, not for test/clean/help.
RULE_GOALS := $(filter-out test bench clean distclean venv help,$(or $(MAKECMDGOALS),all))
ifneq ($(RULE_GOALS),)
$(BUILD)/rules.mk: $(CONFIG) $(INSTALLED) stitchmesh/plan.py stitchmesh/config.py
	@mkdir -p $(BUILD)
	$(PY) -m stitchmesh.plan rules --config $(CONFIG) --build $(BUILD) --bin $(BIN) > $@.tmp
	@mv $@.tmp $@
include $(BUILD)/rules.mk
endif

scene: $(INSTALLED)
	@$(MAKE) --no-print-directory scene-$(or $(SCENE),$(DEFAULT_SCENE))

scenes: $(addprefix scene-,$(ALL_SCENES))

# PNG pictures (rendered off screen): stitch meshes coloured by face shape, patterned ones by
# stitch type
PICTURE_SCENES ?= tube taper hat
PATTERN_PICTURE_SCENES ?= tube sheet hat
RELAX_PICTURE_SCENES ?= flame tube hat
pictures: $(foreach s,$(PICTURE_SCENES),$(BUILD)/pictures/$(s)-tessellate.png) \
          $(foreach s,$(PATTERN_PICTURE_SCENES),$(BUILD)/pictures/$(s)-pattern.png) \
          $(foreach s,$(RELAX_PICTURE_SCENES),$(BUILD)/pictures/$(s)-mesh-relax.png \
            $(BUILD)/pictures/$(s)-mesh-relax-stretch.png)

$(BUILD)/pictures/%-mesh-relax.png: $(BUILD)/%/mesh-relax.h5
	@mkdir -p $(@D)
	$(BIN)/stitchmesh-render $< -o $@ --color stitch_type --views iso,front

$(BUILD)/pictures/%-mesh-relax-stretch.png: $(BUILD)/%/mesh-relax.h5
	@mkdir -p $(@D)
	$(BIN)/stitchmesh-render $< -o $@ --color stretch_area --views iso,front

$(BUILD)/pictures/%-pattern.png: $(BUILD)/%/pattern.h5
	@mkdir -p $(@D)
	$(BIN)/stitchmesh-render $< -o $@ --color stitch_type --views iso,front

$(BUILD)/pictures/%-tessellate.png: $(BUILD)/%/tessellate.h5
	@mkdir -p $(@D)
	$(BIN)/stitchmesh-render $< -o $@ --views iso,side,top

test: $(INSTALLED)
	$(PY) -m pytest -q tests

bench: $(INSTALLED)
	$(PY) bench/run.py

clean:
	rm -rf $(BUILD)

distclean: clean
	rm -rf $(VENV)

help:
	@echo "make                 build the default scene (creates .venv when missing)"
	@echo "make SCENE=name      build one scene;   make scenes   build every scene (-j safe)"
	@echo "make pictures        PNGs: stitch meshes by face shape, patterns by stitch type, relaxed by stretch"
	@echo "make test            run the test suite; make bench   run the benchmarks"
	@echo "make clean           remove build/;     make distclean also removes .venv"
