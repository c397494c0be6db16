# Crowd Cache: every target sets up .venv itself (Python 3.11 + pinned requirements.txt).
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.requirements-installed
BLENDER ?= blender
PYTEST := $(PY) -m pytest -q -p no:cacheprovider

.PHONY: env demo test test-unit test-gl test-bpy test-blender clean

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

# Separate processes: moderngl's standalone context and Blender's gpu module must not share one.
test: $(STAMP)
	$(PYTEST) tests/unit
	$(PYTEST) tests/gl
	$(PYTEST) tests/bpy
	$(PY) tests/blender/run.py

test-unit: $(STAMP)
	$(PYTEST) tests/unit

# The same scripts inside a real Blender executable, where one exists.
test-blender:
	$(BLENDER) -b --factory-startup --python-exit-code 1 --python tests/blender/run.py

clean:
	rm -rf $(VENV) dist build
