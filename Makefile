# bistable_sim: two commands do everything.
#   make run    set up (once) and start the sim node with its default scenario
#   make test   set up (once) and run lint plus the whole test suite

PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
MSGS   := $(wildcard msg_schemas/msg/*.msg) msg_schemas/CMakeLists.txt msg_schemas/package.xml msg_schemas/pyproject.toml

export AMENT_PREFIX_PATH := $(CURDIR)/$(VENV)
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
# Set by the ros-wheels-bootstrapper of whichever venv python started make; inherited, it stops
# this venv's python from setting up its own library path (ImportError in rclpy).
unexport _ROS_WHEELS_BOOTSTRAP_COMPLETE

.PHONY: setup run test lint paper demo bench clean

setup: $(VENV)/.stamp-kernels

$(VENV)/.stamp-deps: requirements.lock
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check --upgrade pip==26.3
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.lock
	@touch $@

$(VENV)/.stamp-msgs: $(VENV)/.stamp-deps $(MSGS)
	$(PY) -m pip install --quiet --disable-pip-version-check --no-build-isolation --no-deps ./msg_schemas
	@touch $@

# The editable install leaves setup.py's data_files out: register the package in the venv's ament
# index by hand, with links to the working tree so edits need no reinstall.
SHARE := $(VENV)/share/bistable_sim
$(VENV)/.stamp-package: $(VENV)/.stamp-msgs setup.py setup.cfg package.xml
	$(PY) -m pip install --quiet --disable-pip-version-check --no-build-isolation --no-deps -e .
	mkdir -p $(SHARE) $(VENV)/share/ament_index/resource_index/packages
	cp resource/bistable_sim $(VENV)/share/ament_index/resource_index/packages/bistable_sim
	ln -sfn $(CURDIR)/package.xml $(SHARE)/package.xml
	ln -sfn $(CURDIR)/config $(SHARE)/config
	ln -sfn $(CURDIR)/msg_schemas/msg $(SHARE)/msg_schemas
	@touch $@

# numba compiles the kernels into its disk cache here, once, rather than in the node before its
# first tick (or in the first test, paper run or atlas worker). numba itself recompiles a kernel
# whose source changed, on its first call.
$(VENV)/.stamp-kernels: $(VENV)/.stamp-package
	$(PY) scripts/compile_kernels.py
	@touch $@

run: setup
	$(VENV)/bin/sim_node --ros-args --params-file config/default.yaml

lint: setup
	$(VENV)/bin/ruff check .

test: setup lint
	$(PY) -m pytest

paper: setup
	$(VENV)/bin/reproduce_paper --out paper_out

demo: setup
	$(PY) scripts/demo.py

bench: setup
	$(PY) bench/model.py
	$(PY) bench/integrator.py
	$(PY) bench/basins.py
	$(PY) bench/bag.py
	$(PY) bench/node.py
	$(PY) bench/atlas.py

clean:
	rm -rf $(VENV) build install log paper_out demo_out
