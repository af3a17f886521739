# rtcore: every command a developer or CI needs. `make help` lists them.
PYTHON   ?= python3
VENV     := .venv
PY       := $(VENV)/bin/python
# Blender 5.3 comes as bpy for Python 3.13 (under pyenv here)
PY313    ?= $(shell pyenv prefix 3.13 2>/dev/null || echo /root/.pyenv/versions/3.13.0)/bin/python
VENV313  := .venv313
PYTEST_ARGS ?=

.PHONY: help setup setup313 demo test test-quick test-core test-bpy addon bench bench-quick gallery clean

help:
	@grep -E '^[a-z0-9-]+:.*?## ' $(MAKEFILE_LIST) | sed 's/:.*## /\t/'

# The venv's own pip (23.2 with Python 3.11, 24.2 with 3.13) installs all of it: no upgrade round trip
PIP      := -m pip install -q --disable-pip-version-check

$(VENV)/.done: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) $(PIP) -e '.[test,bench]' 'bpy>=4.5,<4.6'
	touch $@

$(VENV313)/.done: pyproject.toml
	$(PY313) -m venv $(VENV313)
	$(VENV313)/bin/python $(PIP) -e '.[test]' 'bpy>=5.3,<5.4'
	touch $@

setup: $(VENV)/.done ## create .venv (Python 3.11, bpy 4.5 LTS) with everything installed

setup313: $(VENV313)/.done ## create .venv313 (Python 3.13, bpy 5.3)

demo: setup ## set up and render the demo scene to demo.png
	$(PY) -m rtcore render blend/demo.blend -o demo.png --mode trace

# xdist's loadgroup, in the order tests/conftest.py gives: the tests sharing a module's fixture (a Cycles
# render, a subprocess over several scenes) are one unit on one worker, and long units start first
XDIST    := -n auto --dist loadgroup --no-loadscope-reorder

# Both halves run whatever the first one's result; the target fails if either failed. .venv313 installs
# (disk and network, mostly) while the first half runs; its log is shown only if it fails.
test: setup ## the whole test suite (slow ones too), on every core: bpy 4.5 in .venv, then the add-on with bpy 5.3
	@status=0; log=$$(mktemp); \
	$(MAKE) --no-print-directory setup313 >$$log 2>&1 & setup313=$$!; \
	echo "$(PY) -m pytest -q $(XDIST) $(PYTEST_ARGS)"; \
	$(PY) -m pytest -q $(XDIST) $(PYTEST_ARGS) || status=$$?; \
	if ! wait $$setup313; then cat $$log; rm -f $$log; exit 1; fi; rm -f $$log; \
	echo "$(VENV313)/bin/python -m pytest -q $(XDIST) tests/blender $(PYTEST_ARGS)"; \
	$(VENV313)/bin/python -m pytest -q $(XDIST) tests/blender $(PYTEST_ARGS) || status=$$?; \
	exit $$status

# Other Blender lines, one venv each: BPY=4.2 or 5.0 (Python 3.11), 5.1 or 5.2 (Python 3.13)
BPY      ?= 4.2
BPY_PY   := $(if $(filter 4.% 5.0,$(BPY)),$(PYTHON),$(PY313))
BPY_NEXT := $(shell echo $(BPY) | awk -F. '{print $$1 "." $$2 + 1}')

test-bpy: ## the add-on's tests with another bpy line: make test-bpy BPY=4.2 (or 5.0, 5.1, 5.2), in .venv-bpy$(BPY)
	test -f .venv-bpy$(BPY)/.done || ($(BPY_PY) -m venv .venv-bpy$(BPY) && \
	  .venv-bpy$(BPY)/bin/python $(PIP) -e '.[test]' 'bpy>=$(BPY),<$(BPY_NEXT)' && touch .venv-bpy$(BPY)/.done)
	.venv-bpy$(BPY)/bin/python -m pytest -q $(XDIST) tests/blender $(PYTEST_ARGS)

test-quick: setup ## everything but the tests marked slow (the issues' full-size counts)
	$(PY) -m pytest -q $(XDIST) -m 'not slow' $(PYTEST_ARGS)

test-core: setup ## only the tests that need no Blender
	$(PY) -m pytest -q $(XDIST) -m 'not blender' $(PYTEST_ARGS)

addon: setup ## build the installable extension zip under dist/
	$(PY) addon/build.py

bench: setup ## the full benchmark (bench/results/bench.json and bench.md, the committed results)
	$(PY) -m rtcore bench --json bench/results/bench.json --md bench/results/bench.md

bench-quick: setup ## the quick benchmark (under a minute)
	$(PY) -m rtcore bench --quick

gallery: setup ## render the lecture's gallery, docs/lecture/img/*.png (about a minute)
	$(PY) docs/lecture/gallery.py

clean:
	rm -rf $(VENV) $(VENV313) .venv-bpy* dist build *.egg-info
