# hexfail_mj: `make demo` installs everything and flies the 1,3,5 failure (Table 1, then realistic rotors), an
# octocopter losing motors 1 and 2, and a coaxial X8 losing its front-right arm (motors 1 and 6);
# `make test` runs the tests; `make docs` builds the documentation site into docs/_build/html.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
DOCS_STAMP := $(VENV)/.docs-installed
CORE   := $(wildcard hexfail_mj/core/*.py)
CACHED := $(VENV)/.core-cached

.PHONY: demo test install system-deps bench docs clean

demo: install
	MUJOCO_GL=$${MUJOCO_GL:-osmesa} $(PY) -m hexfail_mj.fly --fail 1,3,5
	MUJOCO_GL=$${MUJOCO_GL:-osmesa} $(PY) -m hexfail_mj.fly --fail 1,3,5 --profile realistic --duration 25
	MUJOCO_GL=$${MUJOCO_GL:-osmesa} $(PY) -m hexfail_mj.fly --airframe octo-x --fail 1,2 --duration 6
	MUJOCO_GL=$${MUJOCO_GL:-osmesa} $(PY) -m hexfail_mj.fly --airframe coax-x8 --fail 1,6 --duration 6

# On every core (pytest-xdist): tests that share a module fixture (a flight) are one unit, flown once, every other
# test function a unit of its own, the slowest first (tests/conftest.py). One worker more than the cores: many
# tests wait on processes of their own (Dask workers, a command line, Xvfb), and the extra worker fills that
# time (2 cores: 3 min 54 s with 3 workers against 4 min 25 s with 2, the same tree).
TEST_WORKERS := $(shell echo $$(( $$(nproc 2>/dev/null || echo 1) + 1 )))
test: install
	MUJOCO_GL=$${MUJOCO_GL:-osmesa} $(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadgroup --no-loadscope-reorder

bench: install
	MUJOCO_GL=$${MUJOCO_GL:-osmesa} $(PY) -m hexfail_mj.bench

# The documentation site (Sphinx, docs/conf.py): every warning is an error (a broken link or anchor, a docstring it
# cannot parse, a module that fails to import), and every page is read afresh (-E), so that a warning of a page
# that did not change is not hidden by an incremental build.
docs: install $(DOCS_STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-osmesa} $(PY) -m sphinx -b html -E -W --keep-going -q docs docs/_build/html
	@echo "docs: docs/_build/html/index.html"

install: system-deps $(STAMP) $(CACHED)

# OSMesa for headless rendering (Debian's libosmesa6) and Xvfb for the viewer test; installed when missing and we
# are root.
system-deps:
	@if ! ldconfig -p 2>/dev/null | grep -q libOSMesa; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing libosmesa6 (headless OpenGL)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libosmesa6 >/dev/null; \
	  else \
	    echo "warning: libOSMesa not found; install Debian's libosmesa6 (or set MUJOCO_GL=egl)"; \
	  fi; \
	fi
	@# Xvfb for the test of fly --viewer (a virtual display); installed when missing and we are root.
	@if ! command -v xvfb-run >/dev/null; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing xvfb (virtual display for the viewer test)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq xvfb xauth libgl1 libglx-mesa0 >/dev/null; \
	  else \
	    echo "warning: xvfb-run not found; install Debian's xvfb for the viewer test"; \
	  fi; \
	fi

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[test,gym]"
	touch $(STAMP)

$(DOCS_STAMP): $(STAMP) pyproject.toml
	$(PY) -m pip install -q -e ".[docs]"
	touch $(DOCS_STAMP)

# numba's cache of the flight core, so that the first fly, re-planning flight and campaign compile nothing (it
# says so in one line); again after a change to the core or its dependencies.
$(CACHED): $(STAMP) $(CORE)
	@$(PY) -m hexfail_mj.precompile
	@touch $(CACHED)

clean:
	rm -rf $(VENV) build *.egg-info docs/_build docs/api
