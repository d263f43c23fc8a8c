# toonbake's sample build: generated meshes -> bakes (-> toon shading, sweeps).
#
#   make -C samples            # everything, full size
#   make -C samples -j2        # the same, two jobs at a time
#   make -C samples SIZE=256 SCALE=small   # a quick small build (the tests use this)
#   make -C samples clean
#
# Every command writes its outputs atomically and exits non-zero on failure,
# so an interrupted or failed rule never leaves a target Make would trust.

TOONBAKE ?= toonbake
PYTHON ?= python3
SIZE ?= 1024
SCALE ?= full
BUILD ?= build
Q ?= --quiet

MESHES := $(BUILD)/bricks.obj $(BUILD)/bricks-quad.obj $(BUILD)/rock.obj
bake_outputs = $(addprefix $(BUILD)/$(1).,normals.exr normals.png low.obj bake.json)

.PHONY: all meshes bakes clean
.DELETE_ON_ERROR:

all: bakes

meshes: $(MESHES)

bakes: $(call bake_outputs,bricks) $(call bake_outputs,rock)

$(MESHES) &: generate.py
	$(PYTHON) generate.py $(BUILD) --scale $(SCALE)

$(call bake_outputs,bricks) &: $(BUILD)/bricks.obj $(BUILD)/bricks-quad.obj
	$(TOONBAKE) bake $< --low $(BUILD)/bricks-quad.obj --size $(SIZE) --samples 4 --out-dir $(BUILD) $(Q)

$(call bake_outputs,rock) &: $(BUILD)/rock.obj
	$(TOONBAKE) bake $< --size $(SIZE) --out-dir $(BUILD) $(Q)

clean:
	rm -rf $(BUILD)
