# celtex: two commands for a fresh machine.
#   make demo   sets everything up and renders the sample ball shot
#   make test   sets everything up and runs the tests
# Both are idempotent: the second time they only check and run.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.celtex-installed
# Mesa's EGL and llvmpipe, for headless OpenGL rendering (moderngl) without a GPU
DEBIAN_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1 libgl1
BENCH_EXTRAS := .[test,bench]
# Run a pip command with its output in $(VENV)/setup.log, shown in full only when it fails:
# pip and setuptools print notices even with -q (BuildBackendWarning blocks about editable
# installs) that a newcomer reads as errors.
quietly = { $(1); } > $(VENV)/setup.log 2>&1 || { cat $(VENV)/setup.log; echo "celtex: setup failed; the log above is also in $(VENV)/setup.log"; exit 1; }

.PHONY: setup system-packages demo test bench mutants clean-cache

setup: system-packages $(STAMP)

system-packages:
	@missing=$$(for p in $(DEBIAN_PACKAGES); do dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q 'ok installed' || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "celtex: installing Debian packages: $$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing; \
	  elif command -v dpkg-query >/dev/null; then \
	    echo "celtex: missing Debian packages for headless OpenGL: $$missing"; \
	    echo "        install them with: sudo apt-get install $$missing"; exit 1; \
	  else \
	    echo "celtex: not a Debian system; make sure Mesa's EGL and llvmpipe (or a GPU driver with EGL) are installed"; \
	  fi; \
	fi

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "celtex needs Python >= 3.11, found " + sys.version.split()[0])'
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@echo "celtex: installing celtex and its Python packages into $(VENV) (log: $(VENV)/setup.log)"
	@$(call quietly,$(PY) -m pip install -q --upgrade pip && $(PY) -m pip install -q -e '.[test]')
	@touch $(STAMP)

demo: setup
	$(VENV)/bin/celtex render sample_shots/ball/shot.usda --workers 2
	@echo "frames:        sample_shots/ball/render/ball.####.exr (scene-linear) and ball.####.png (preview)"
	@echo "contact sheet: sample_shots/ball/render/ball_contact_sheet.png"

# one pytest worker per core; a test file's tests stay on one worker (they share its module fixtures)
test: setup
	$(PY) -m pytest -n auto --dist loadfile

bench: setup
	@$(PY) -c 'import matplotlib' 2>/dev/null || $(call quietly,$(PY) -m pip install -q -e '$(BENCH_EXTRAS)')
	$(PY) bench/run.py

# mutation testing of the core modules, one at a time (hours on two cores; not part of make test):
#   make mutants [MODULES="warp fit"]   results in mutants/results/
mutants: setup
	@$(PY) -c 'import cosmic_ray' 2>/dev/null || $(PY) -m pip install -q -e '.[test,mutants]'
	$(PY) mutants/run.py $(MODULES)

clean-cache:
	rm -rf sample_shots/*/.celtex sample_shots/*/render
