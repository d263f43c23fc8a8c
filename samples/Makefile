# toonbake's sample build: generated meshes -> bakes -> toon atlases, light
# sweeps and billboards. It is also the working example of driving toonbake
# from Make:
#
#   make -C samples                          # everything, full size
#   make -C samples -j2                      # two jobs at a time
#   make -C samples SIZE=128 SCALE=small     # a quick small build (the tests use it)
#   make -C samples clean
#
# Every toonbake command writes its outputs atomically and exits non-zero on
# failure, so a failed or interrupted rule never leaves a target behind.
# Commands with several outputs use grouped targets (&:); commands that read
# more than their first argument write a depfile (--depfile) that is
# included below, so Make knows about every input.

TOONBAKE ?= toonbake
PYTHON ?= python3
SIZE ?= 1024
SCALE ?= full
FRAMES ?= 24
BUILD ?= build
Q ?= --quiet

B := $(BUILD)
comma := ,
MESHES := $(B)/bricks.obj $(B)/bricks-quad.obj $(B)/rock.obj $(B)/part.obj $(B)/prop.obj $(B)/prop-low.obj $(B)/mossy.obj
RAMPS := $(B)/ramp-sunset.png $(B)/ramp-packed.png
SAMPLES := bricks rock part
TOONS := two-tone three-tone cool-warm sunset packed

# A ramp argument: a built-in name, or one of the generated images.
ramp_arg = $(if $(filter sunset packed,$(1)),$(B)/ramp-$(1).png,$(1))
ramp_dep = $(if $(filter sunset packed,$(1)),$(B)/ramp-$(1).png)

# Each command's arguments are written once; its targets come from the
# command itself (--print-outputs), so the naming rules live in toonbake only.
# Depfiles are left out: they are included below, and a file Make includes
# must not also be a target, or Make restarts itself to remake it.
outputs = $(filter-out %.d,$(shell $(TOONBAKE) $(1) --print-outputs))
bake_args = $(B)/$(1).obj --out-dir $(B) --size $(SIZE) $(2)
sweep_args = $(B)/$(1).normals.png -o $(B)/$(1)-sweep/$(1).%04d.png --frames $(FRAMES) --elevation 35 --ramp three-tone --sheet $(B)/$(1).sweep.png --columns 6 --apng $(B)/$(1).sweep.apng
BRICKS_BAKE := $(call bake_args,bricks,--low $(B)/bricks-quad.obj --samples 4 --depfile $(B)/bricks.bake.d)
ROCK_BAKE := $(call bake_args,rock)
PART_BAKE := $(call bake_args,part,--faces 1500 --samples 4)
# Bake groups: the prop's low objects (Slab_low, ...) each baked against
# their own high objects only (Slab_high, ...), so the stone's rays do not
# land on the crystal beside it. The mossy rock's own colours: an albedo map.
# Both at half the map size: they are small in the README, and quick.
HALF := $(shell echo $$(($(SIZE) / 2)))
PROP_BAKE := $(B)/prop.obj --low $(B)/prop-low.obj --match names --out-dir $(B) --size $(HALF) --samples 2 --depfile $(B)/prop.bake.d
MOSSY_BAKE := $(B)/mossy.obj --faces 3000 --maps normals$(comma)albedo --out-dir $(B) --size $(HALF)
PART_BILLBOARD := $(B)/part.obj -o $(B)/part.front.png --view 20,25 --size $(SIZE) --samples 4
ROCK_VIEWS := $(B)/rock.obj -o $(B)/rock.views.png --views front,right,back,left --size $(SIZE)
ROCK_IMPOSTOR := $(B)/rock.obj -o $(B)/rock.impostor.png --octahedral 6 --size $(shell echo $$(($(SIZE) / 4)))

.PHONY: all meshes bakes toons sweeps billboards previews exports readme-images clean
.DELETE_ON_ERROR:

all: bakes toons sweeps billboards previews exports

meshes: $(MESHES) $(RAMPS)
bakes: $(call outputs,bake $(BRICKS_BAKE)) $(call outputs,bake $(ROCK_BAKE)) $(call outputs,bake $(PART_BAKE)) \
	$(call outputs,bake $(PROP_BAKE)) $(call outputs,bake $(MOSSY_BAKE))
toons: $(foreach s,$(SAMPLES),$(foreach t,$(TOONS),$(B)/$(s).$(t).png)) $(B)/bricks.thick.png $(B)/prop.three-tone.png $(B)/mossy.toon.png
sweeps: $(foreach s,$(SAMPLES),$(B)/$(s).sweep.png)
previews: $(B)/rock.preview.png $(B)/part.preview.png $(B)/bricks.preview.png $(B)/rock.turntable.png $(B)/prop.preview.png $(B)/mossy.preview.png
exports: $(B)/rock.glb $(B)/part.glb $(B)/bricks.glb
billboards: $(B)/part.front.two-tone.png $(B)/part.front.two-tone-b.png $(B)/rock.views.png $(B)/rock.impostor.png

$(MESHES) $(RAMPS) &: generate.py
	$(PYTHON) generate.py $(B) --scale $(SCALE)

# --- bakes ------------------------------------------------------------------
$(call outputs,bake $(BRICKS_BAKE)) &: $(B)/bricks.obj $(B)/bricks-quad.obj
	$(TOONBAKE) bake $(BRICKS_BAKE) $(Q)

$(call outputs,bake $(ROCK_BAKE)) &: $(B)/rock.obj
	$(TOONBAKE) bake $(ROCK_BAKE) $(Q)

$(call outputs,bake $(PART_BAKE)) &: $(B)/part.obj
	$(TOONBAKE) bake $(PART_BAKE) $(Q)

$(call outputs,bake $(PROP_BAKE)) &: $(B)/prop.obj $(B)/prop-low.obj
	$(TOONBAKE) bake $(PROP_BAKE) $(Q)

$(call outputs,bake $(MOSSY_BAKE)) &: $(B)/mossy.obj
	$(TOONBAKE) bake $(MOSSY_BAKE) $(Q)

# --- toon atlases: every sample with every ramp ----------------------------
define toon_rule
$(B)/$(1).$(2).png: $(B)/$(1).normals.png $(call ramp_dep,$(2))
	$(TOONBAKE) shade $$< -o $$@ --ramp $(call ramp_arg,$(2)) --depfile $(B)/$(1).$(2).d $(Q)
endef
$(foreach s,$(SAMPLES),$(foreach t,$(TOONS),$(eval $(call toon_rule,$(s),$(t)))))

# The prop's toon atlas; the mossy rock toon-shaded in its own colour (the
# albedo map times the ramp, untinted).
$(B)/prop.three-tone.png: $(B)/prop.normals.png
	$(TOONBAKE) shade $< -o $@ --ramp three-tone $(Q)

$(B)/mossy.toon.png: $(B)/mossy.normals.png $(B)/mossy.albedo.png
	$(TOONBAKE) shade $< -o $@ --ramp three-tone --base-color 1,1,1 --albedo $(B)/mossy.albedo.png $(Q)

# Thick outlines (the paper's Fig. 5): the same map, lines grown by 3 texels.
$(B)/bricks.thick.png: $(B)/bricks.normals.png
	$(TOONBAKE) shade $< -o $@ --ramp three-tone --edge-width 3 $(Q)

# --- light sweeps: FRAMES frames, a contact sheet and a looping APNG --------
define sweep_rule
$(call outputs,sweep $(call sweep_args,$(1))) &: $(B)/$(1).normals.png
	$(TOONBAKE) sweep $(call sweep_args,$(1)) $(Q)
endef
$(foreach s,$(SAMPLES),$(eval $(call sweep_rule,$(s))))

# --- billboards (the paper's Fig. 7): sprites, shaded; an impostor atlas ---
$(call outputs,billboard $(PART_BILLBOARD)) &: $(B)/part.obj
	$(TOONBAKE) billboard $(PART_BILLBOARD) $(Q)

$(B)/part.front.two-tone.png: $(B)/part.front.png
	$(TOONBAKE) shade $< -o $@ --ramp two-tone --light 0.4,0.7,0.6 $(Q)

$(B)/part.front.two-tone-b.png: $(B)/part.front.png
	$(TOONBAKE) shade $< -o $@ --ramp two-tone --light -0.7,0.3,0.5 $(Q)

$(call outputs,billboard $(ROCK_VIEWS)) &: $(B)/rock.obj
	$(TOONBAKE) billboard $(ROCK_VIEWS) $(Q)

$(call outputs,billboard $(ROCK_IMPOSTOR)) &: $(B)/rock.obj
	$(TOONBAKE) billboard $(ROCK_IMPOSTOR) $(Q)

# --- previews on the mesh, turntables, glTF exports -------------------------
# A preview renders the low mesh with its normal map shaded live (as shade
# would), beside the high mesh (--compare, with a similarity figure), and a
# labelled contact sheet of the toon atlases on the mesh.
preview_args = $(B)/$(1).low.obj -o $(B)/$(1).preview.png --normal-map $(B)/$(1).normals.png --ramp three-tone \
	--compare $(B)/$(1).obj --texture $(B)/$(1).two-tone.png --texture $(B)/$(1).cool-warm.png --texture $(B)/$(1).sunset.png \
	--contact-sheet $(B)/$(1).contact.png --view $(2) --size $(SIZE)x$(shell echo $$(($(SIZE) * 3 / 4))) --samples 4 \
	--background '\#eeeeee' --depfile $(B)/$(1).preview.d
TURNTABLE := $(B)/rock.low.obj -o $(B)/rock-turntable/rock.%04d.png --texture $(B)/rock.three-tone.png --turntable 12 \
	--sheet $(B)/rock.turntable.png --columns 6 --size $(shell echo $$(($(SIZE) / 2))) --samples 2 --depfile $(B)/rock.turntable.d

define preview_rule
$(call outputs,preview $(call preview_args,$(1),$(2))) &: $(call bake_for,$(1)) $(B)/$(1).two-tone.png $(B)/$(1).cool-warm.png $(B)/$(1).sunset.png
	$(TOONBAKE) preview $(call preview_args,$(1),$(2)) $(Q)
endef
bake_for = $(B)/$(1).low.obj $(B)/$(1).normals.png $(B)/$(1).obj
$(eval $(call preview_rule,rock,30$(comma)20))
$(eval $(call preview_rule,part,35$(comma)40))
$(eval $(call preview_rule,bricks,0$(comma)0))

# The prop beside its high objects; the mossy rock in its own colour.
PROP_PREVIEW := $(B)/prop.low.obj -o $(B)/prop.preview.png --normal-map $(B)/prop.normals.png --ramp three-tone \
	--compare $(B)/prop.obj --view 30,20 --size $(shell echo $$(($(SIZE) * 3 / 4)))x$(HALF) --samples 2 --background '\#eeeeee'
MOSSY_PREVIEW := $(B)/mossy.low.obj -o $(B)/mossy.preview.png --normal-map $(B)/mossy.normals.png --albedo $(B)/mossy.albedo.png \
	--ramp three-tone --base-color 1,1,1 --view 30,20 --size $(shell echo $$(($(SIZE) * 3 / 4)))x$(HALF) --samples 2 --background '\#eeeeee'

$(call outputs,preview $(PROP_PREVIEW)) &: $(B)/prop.low.obj $(B)/prop.normals.png $(B)/prop.obj
	$(TOONBAKE) preview $(PROP_PREVIEW) $(Q)

$(call outputs,preview $(MOSSY_PREVIEW)) &: $(B)/mossy.low.obj $(B)/mossy.normals.png $(B)/mossy.albedo.png
	$(TOONBAKE) preview $(MOSSY_PREVIEW) $(Q)

$(call outputs,preview $(TURNTABLE)) &: $(B)/rock.low.obj $(B)/rock.three-tone.png
	$(TOONBAKE) preview $(TURNTABLE) $(Q)

$(B)/%.glb: $(B)/%.low.obj $(B)/%.three-tone.png
	$(TOONBAKE) export $< --texture $(B)/$*.three-tone.png -o $@ $(Q)

# --- the README's pictures (docs/images), from this build -----------------
# With the public scans beside the checkout (../shared/meshes), the billboard
# of a real scan too.
DOCS ?= ../docs/images
BUNNY ?= ../../shared/meshes/stanford-bunny.obj
README_IMAGES := bricks.normals.png bricks.two-tone.png bricks.three-tone.png bricks.cool-warm.png \
	bricks.packed.png bricks.thick.png bricks.sweep.png rock.normals.png rock.sunset.png rock.sweep.png \
	part.normals.png part.three-tone.png part.front.two-tone.png part.front.two-tone-b.png \
	rock.views.png rock.impostor.png rock.preview.png rock.contact.png rock.turntable.png part.preview.png \
	part.contact.png bricks.contact.png prop.normals.png prop.three-tone.png prop.preview.png \
	mossy.albedo.png mossy.toon.png mossy.preview.png
BUNNY_IMAGES := $(if $(wildcard $(BUNNY)),bunny.side.png bunny.side.key.png bunny.side.rim.png bunny.impostor.png)

$(B)/bunny.side.png $(B)/bunny.side.json &: $(BUNNY)
	$(TOONBAKE) billboard $< -o $(B)/bunny.side.png --view 60,15 --size $(SIZE) --samples 4 $(Q)
$(B)/bunny.side.key.png: $(B)/bunny.side.png
	$(TOONBAKE) shade $< -o $@ --ramp two-tone --light 0.3,0.6,1 $(Q)
$(B)/bunny.side.rim.png: $(B)/bunny.side.png
	$(TOONBAKE) shade $< -o $@ --ramp two-tone --light -0.9,0.4,-0.2 $(Q)
$(B)/bunny.impostor.png $(B)/bunny.impostor.json &: $(BUNNY)
	$(TOONBAKE) billboard $< -o $(B)/bunny.impostor.png --octahedral 6 --size $(shell echo $$(($(SIZE) / 4))) $(Q)

readme-images: $(addprefix $(B)/,$(README_IMAGES) $(BUNNY_IMAGES))
	$(PYTHON) docs_images.py $(B) $(DOCS) $(README_IMAGES) $(BUNNY_IMAGES)

-include $(wildcard $(B)/*.d)

clean:
	rm -rf $(B)
