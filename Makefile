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

# the folders and files named on the command line become targets: make cannot name a path
# with a space or a % there (the rules generated from pipeline.toml refuse the rest by key)
define STITCHMESH_PATH_CHECK
$(if $(filter-out 1,$(words $($(1))))$(findstring %,$($(1))),$(error stitchmesh: error: key \
  $(1): the path '$($(1))' holds a space or a %, which the Make rules cannot name; fix: use \
  a path of letters, digits and - _ . / + , @ only))
endef
$(foreach v,BUILD CONFIG VENV,$(eval $(call STITCHMESH_PATH_CHECK,$(v))))

.PHONY: all scene scenes batch report check-vtk pictures atlas swatches docs test bench clean distclean venv help FORCE

all: scene

$(INSTALLED): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	@touch $@

venv: $(INSTALLED)

# Rules are needed only for building scenes, not for test/clean/help.
RULE_GOALS := $(filter-out test bench docs clean distclean venv help report,$(or $(MAKECMDGOALS),all))
ifneq ($(RULE_GOALS),)
$(BUILD)/rules.mk: $(CONFIG) $(INSTALLED) stitchmesh/plan.py stitchmesh/config.py \
                   stitchmesh/stagespec.py stitchmesh/registry.py
	@mkdir -p $(BUILD)
	$(PY) -m stitchmesh.plan rules --config $(CONFIG) --build $(BUILD) --bin $(BIN) > $@.$$$$.tmp \
	  && mv $@.$$$$.tmp $@ || { rm -f $@.$$$$.tmp; exit 2; }
include $(BUILD)/rules.mk
# rules written for another folder (this one was copied from it) are written again
ifneq ($(STITCHMESH_RULES_BUILD),$(abspath $(BUILD)))
$(BUILD)/rules.mk: FORCE
endif
endif

scene: $(INSTALLED)
	@$(MAKE) --no-print-directory scene-$(or $(SCENE),$(DEFAULT_SCENE))
	@$(PY) -m stitchmesh.report --config $(CONFIG) --build $(BUILD) --where $(or $(SCENE),$(DEFAULT_SCENE))

# every scene, each on its own (-k: a failing scene does not stop the others, and -j runs them
# side by side), then the batch report (build/report.md, .csv): what each made and cost, and
# which failed and why; exits non-zero when one failed
# (SWEEP=name: the scenes a [sweeps.name] table of pipeline.toml expands into)
SCENE_LIST = $(if $(SWEEP),$(or $(SWEEP_$(SWEEP)),$(error no sweep named $(SWEEP) in $(CONFIG))),$(or $(SCENES),$(ALL_SCENES)))
scenes: $(INSTALLED)
	@$(MAKE) --no-print-directory -k $(addprefix scene-,$(SCENE_LIST)); status=$$?; \
	  $(PY) -m stitchmesh.report --config $(CONFIG) --build $(BUILD) --scenes $(SCENE_LIST); \
	  exit $$status

# the same scenes (or SCENES=..., SWEEP=name) on the Snakemake workflow engine, JOBS at a time
# (pip install -e '.[batch]'; docs/BATCH.md shows a cluster run): the workflow is
# generated from the same stage declarations as the make rules, into $(BUILD)/Snakefile
SNAKEMAKE ?= $(BIN)/snakemake
JOBS ?= 2
batch: $(INSTALLED)
	@command -v $(SNAKEMAKE) >/dev/null 2>&1 || { echo "make batch needs Snakemake (an optional"\
	  "extra): $(PY) -m pip install -e '.[batch]'" >&2; exit 2; }
	@$(PY) -m stitchmesh.plan snakefile --config $(CONFIG) --build $(BUILD) --bin $(BIN) \
	  > $(BUILD)/Snakefile.$$$$.tmp && mv $(BUILD)/Snakefile.$$$$.tmp $(BUILD)/Snakefile \
	  || { rm -f $(BUILD)/Snakefile.$$$$.tmp; exit 2; }
	@$(SNAKEMAKE) $(foreach s,$(SCENE_LIST),scene_$(subst -,_,$(s))) -s $(BUILD)/Snakefile \
	  --cores $(JOBS) --keep-going --printshellcmds $(SNAKEMAKE_FLAGS); status=$$?; \
	  $(PY) -m stitchmesh.report --config $(CONFIG) --build $(BUILD) --scenes $(SCENE_LIST); \
	  exit $$status

report: $(INSTALLED)
	$(PY) -m stitchmesh.report --config $(CONFIG) --build $(BUILD)

# every .vtu and .vtp under the build folder opened in ParaView's pvpython (apt-get install
# paraview), as our users open them
PVPYTHON ?= pvpython
check-vtk:
	@command -v $(PVPYTHON) >/dev/null || { echo "check-vtk needs pvpython (apt-get install paraview)"; exit 2; }
	@find $(BUILD) -name '*.vtu' -o -name '*.vtp' | sort | xargs $(PVPYTHON) --force-offscreen-rendering stitchmesh/pvcheck.py

# PNG pictures (rendered off screen) of every scene whose outputs include "pictures": each
# stage renders the pictures it declares (stitch meshes by face shape, patterns by stitch
# type, relaxed meshes by stretch, yarns as tubes); then the atlas of every stitch type's yarn
# and a swatch in yarn of every built-in pattern (its own pipeline.toml, run by a sub-make)
pictures: $(PICTURES) $(if $(SWATCH_RUN),,atlas swatches)

ATLAS := $(BUILD)/pictures/stitch-atlas.png
atlas: $(ATLAS)
$(ATLAS): $(INSTALLED) $(wildcard stitch_types/*.toml) stages/yarn_gen/models.py
	@mkdir -p $(@D)
	$(PY) -m stitchmesh.stages.yarn_gen.atlas -o $@

swatches: $(INSTALLED)
	$(PY) bench/swatches.py -o $(BUILD)/swatches/pipeline.toml
	@$(MAKE) --no-print-directory SWATCH_RUN=1 CONFIG=$(BUILD)/swatches/pipeline.toml \
	  BUILD=$(BUILD)/swatches pictures

# the parameter reference, generated from the stage declarations
docs: $(INSTALLED)
	$(PY) -m stitchmesh.plan docs > docs/PARAMETERS.md.tmp && mv docs/PARAMETERS.md.tmp docs/PARAMETERS.md

# with pytest-xdist installed (the test extra), on TEST_JOBS worker processes: the cores other
# work leaves free (stitchmesh.numerics.threads, as the kernels pick theirs); 1 runs them in
# this process; tests marked with an xdist_group run on one worker, one after another
TEST_JOBS ?= $(shell $(PY) -c 'from stitchmesh.numerics.threads import free_cores; print(free_cores())' 2>/dev/null || echo 1)
XDIST = $(shell $(PY) -c 'import xdist' 2>/dev/null && echo yes)
test: $(INSTALLED)
	$(PY) -m pytest -q tests $(if $(and $(XDIST),$(filter-out 0 1,$(TEST_JOBS))),-n $(TEST_JOBS) --dist loadgroup)

BENCH_INSTALLED := $(VENV)/.bench-installed
$(BENCH_INSTALLED): $(INSTALLED)
	$(PY) -m pip install --quiet -e '.[test,bench]'
	@touch $@

bench: $(BENCH_INSTALLED)
	$(PY) bench/run.py

clean:
	rm -rf $(BUILD)

distclean: clean
	rm -rf $(VENV)

help:
	@echo "make                 build the default scene (creates .venv when missing)"
	@echo "make SCENE=name      build one scene;   make scenes   build every scene (-j safe; a failing"
	@echo "                     scene does not stop the others) and write build/report.md and .csv"
	@echo "make batch           the same scenes on the Snakemake workflow engine (JOBS=2, SCENES=..., SWEEP=name;"
	@echo "                     pip install -e '.[batch]'; SNAKEMAKE_FLAGS='--executor slurm ...' for a cluster)"
	@echo "make scenes SWEEP=x  the scenes a [sweeps.x] table expands into, under make"
	@echo "make report          the batch report of what is built now"
	@echo "make pictures        PNGs of the scenes with the pictures output (by shape, stitch type, stretch,"
	@echo "                     yarn), the stitch-type atlas and a yarn swatch of every built-in pattern"
	@echo "make STAGE=program   run another program for a stage (TESSELLATE=./mine, MESH_RELAX=...)"
	@echo "make docs            regenerate docs/PARAMETERS.md from the stage declarations"
	@echo "make test            run the test suite; make bench   run the benchmarks"
	@echo "make clean           remove build/;     make distclean also removes .venv"
