# TDL: `make demo` sets up .venv and runs the main job; `make test` sets up .venv and runs every test.
# Both create .venv and install the project (editable) with its test dependencies when missing.

SHELL := /bin/bash
# The first Python that actually runs, 3.11 first: every dependency has a wheel for it (pybullet has
# none for 3.12, where pip builds it from source, about 10 minutes), the ROS 2 Jazzy wheels included;
# then 3.12. pyenv's shims only run versions that are selected, so its install folders are tried too.
PYTHON ?= $(shell for p in python3.11 $(wildcard $(HOME)/.pyenv/versions/3.11*/bin/python3.11) /usr/bin/python3.11 \
                   python3.12 $(wildcard $(HOME)/.pyenv/versions/3.12*/bin/python3.12) /usr/bin/python3.12 python3; do \
            $$p -c 'import sys; assert sys.version_info >= (3, 10)' >/dev/null 2>&1 && { command -v $$p; break; }; done)
VENV := .venv
PY := $(VENV)/bin/python
# ROS 2 Jazzy comes from the ros-jazzy-* wheels (Python 3.11 or 3.12, Linux x86_64/aarch64). Set ROS=0
# on a machine with a system ROS 2 Jazzy (or where the wheels do not exist) to skip them.
ROS ?= $(shell $(PYTHON) -c 'import sys,platform; print(int(sys.version_info[:2] in ((3,11),(3,12)) and sys.platform=="linux" and platform.machine() in ("x86_64","aarch64")))')
comma := ,
EXTRAS := test$(if $(filter 1,$(ROS)),$(comma)ros)

.PHONY: demo test venv web editor clean

# The web app (tdl serve): Leaflet and esbuild from npm (web/package-lock.json), bundled into
# tdl_web/static; nothing is fetched at run time.
WEB_APP := tdl_web/static/index.html
$(WEB_APP): web/package.json web/package-lock.json web/build.mjs web/index.html $(wildcard web/src/*)
	cd web && npm ci --no-audit --no-fund --loglevel=error && node build.mjs

web: $(WEB_APP)

# rosidl_parser pulls in the old `lark-parser`, which ships a `lark` module of its own: lark 1.x (the
# one tdl_core's grammar needs) is reinstalled last so that it is the one on disk.
$(VENV)/.installed: pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[$(EXTRAS)]'
	$(PY) -m pip install --quiet --force-reinstall --no-deps 'lark>=1.2,<2'
	touch $@

venv: $(VENV)/.installed

demo: venv web
	bash tools/demo.sh

test: venv web
	bash tools/test.sh

clean:
	rm -rf $(VENV) build tdl_web/static web/node_modules
