# Crowd Cache: every target sets up .venv itself (Python 3.11 + pinned requirements.txt).
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.requirements-installed
BLENDER ?= blender
PYTEST := $(PY) -m pytest -q -p no:cacheprovider

.PHONY: env demo build pictures lint format test test-unit test-gl test-bpy test-blender test-gui test-matrix clean

env: $(STAMP)

# Reinstall only when requirements.txt changes; a second run is instant.
$(STAMP): requirements.txt
	@command -v $(PYTHON) >/dev/null 2>&1 || { \
	  echo "error: Crowd Cache needs Python 3.11 (bpy 5.0.1 is built only for 3.11); install python3.11 or run make PYTHON=/path/to/python3.11"; exit 1; }
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' || { \
	  echo "error: $(PYTHON) is Python $$($(PYTHON) -c 'import platform; print(platform.python_version())'), Crowd Cache needs Python 3.11 (bpy 5.0.1 is built only for 3.11)"; exit 1; }
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --disable-pip-version-check -q -r requirements.txt
	@touch $(STAMP)

demo: $(STAMP)
	$(PY) -m crowd_cache_addon demo

# dist/crowd_cache-<version>.zip through Blender's own extension builder, validated.
build: $(STAMP)
	$(PY) tools/build_extension.py --output-dir dist

# docs/images/crowd_*.png, drawn headless through the add-on's own draw function.
pictures: $(STAMP)
	$(PY) tools/doc_pictures.py

# ruff's checks and its formatter (pyproject.toml); `make format` rewrites what --check refuses.
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: $(STAMP)
	$(VENV)/bin/ruff format .

# Separate processes: moderngl's standalone context and Blender's gpu module must not share one.
test: lint
	$(PYTEST) tests/unit
	$(PYTEST) tests/gl
	$(PYTEST) tests/bpy
	$(PY) tests/blender/run.py

test-unit: $(STAMP)
	$(PYTEST) tests/unit

# The same scripts inside a real Blender executable, where one exists.
test-blender:
	$(BLENDER) -b --factory-startup --python-exit-code 1 --python tests/blender/run.py

# tests/gui/check_*.py, each in a real Blender 4.3.2 window on a virtual screen, from a Debian 13
# root folder that the first run sets up in .gui/ (root rights and Debian's mirror needed);
# GUI_ROOT=/path/to/root reuses another checkout's, GUI_CHECKS=name,name runs only those.
# Screenshots, logs and results.json go to out/gui/ (docs/compatibility.md, "The real window").
test-gui: $(STAMP)
	setpriv --pdeathsig KILL tests/gui/run.sh

# The unit, bpy and Blender-script suites on the older LTS releases, each in its own environment
# (.venv-bpy-4.2, .venv-bpy-4.5) pinned by requirements-bpy-<version>.txt; every version runs,
# then the target fails if any did.
MATRIX := 4.2 4.5

.venv-bpy-%/.requirements-installed: requirements-bpy-%.txt
	@test -x .venv-bpy-$*/bin/python || $(PYTHON) -m venv .venv-bpy-$*
	.venv-bpy-$*/bin/python -m pip install --disable-pip-version-check -q -r $<
	@touch $@

test-matrix: $(MATRIX:%=.venv-bpy-%/.requirements-installed)
	@failed=""; for v in $(MATRIX); do \
	  py=.venv-bpy-$$v/bin/python; start=$$(date +%s); \
	  echo "== bpy $$v ($$(sed -n 's/^bpy==//p' requirements-bpy-$$v.txt))"; \
	  $$py -m pytest -q -p no:cacheprovider tests/unit && \
	  $$py -m pytest -q -p no:cacheprovider tests/bpy && \
	  $$py tests/blender/run.py && result=passed || { result=FAILED; failed="$$failed $$v"; }; \
	  echo "== bpy $$v: $$result in $$(( $$(date +%s) - start )) s"; \
	done; test -z "$$failed" || { echo "test-matrix: failed on bpy$$failed"; exit 1; }

clean:
	rm -rf $(VENV) .venv-bpy-* dist build
