# The two commands a new user needs: `make demo` and `make test`.
# Each creates .venv with Python 3.12 (drake 1.58 needs it) when missing and
# installs the project editable with its dev extra before it runs.

VENV := .venv
STAMP := $(VENV)/.installed-stamp
# The first interpreter found that really is Python 3.12 (a pyenv shim may
# exist on the PATH and still not run).
PYTHON312 := $(shell for p in python3.12 $$(pyenv root 2>/dev/null)/versions/3.12*/bin/python3.12 \
	$$HOME/.pyenv/versions/3.12*/bin/python3.12 /usr/local/bin/python3.12 /usr/bin/python3.12; do \
	"$$p" -c 'import sys; assert sys.version_info[:2] == (3, 12)' >/dev/null 2>&1 && { echo "$$p"; break; }; \
	done)

.PHONY: demo test test-fast lint bench peers clean

# Both virtual environments (.venv and the peers' .venv-peers).
%/bin/python:
	@if [ -z "$(PYTHON312)" ]; then \
		echo "error: Python 3.12 not found; install it (e.g. 'pyenv install 3.12') - drake 1.58 needs it"; \
		exit 1; fi
	"$(PYTHON312)" -m venv $*
	$*/bin/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(VENV)/bin/python
	$(VENV)/bin/python -m pip install --quiet -e '.[dev]'
	$(VENV)/bin/python -m fgm_drake.compile_kernels
	@touch $(STAMP)

# The main job: a short batch of grasp trials on the embedded default
# scenario (after planning on the bundled RGB-D image files).
demo: $(STAMP)
	$(VENV)/bin/fgm-drake demo --output demo_output/plan
	$(VENV)/bin/fgm-drake trials --name default --output demo_output/trials --html

# PYTEST_ARGS: more options for pytest (CI adds --durations=25).
test: $(STAMP)
	$(VENV)/bin/python -m pytest $(PYTEST_ARGS)

# The numpy core and the quick system tests, in under a minute on 2 cores:
# all but the tests marked slow (over a few seconds), browser (Chromium) and
# peers (.venv-peers); the markers are in pyproject.toml and tests/conftest.py.
test-fast: $(STAMP)
	$(VENV)/bin/python -m pytest -m "not slow and not browser and not peers" $(PYTEST_ARGS)

lint: $(STAMP)
	$(VENV)/bin/ruff check fgm_drake systems tests benchmarks tools examples

bench: $(STAMP)
	$(VENV)/bin/python benchmarks/planner.py

# The peer planners' heavy environment (Contact-GraspNet: torch with its NVIDIA
# runtime wheels, ~5 GB even on CPU), kept apart from .venv so that `make test`
# never needs it. cgn-pytorch pins dozens of old exact versions, so it goes in
# with --no-deps beside only what its inference imports; its point-cloud ops
# (fps, radius, knn) come from our pure-torch versions at load time
# (systems/contact_graspnet_worker.py), as pyg-lib is not on PyPI. torch and
# torch-geometric are pinned to the versions the worker was measured with.
PEERS_VENV := .venv-peers
PEERS_STAMP := $(PEERS_VENV)/.installed-stamp

$(PEERS_STAMP): | $(PEERS_VENV)/bin/python
	$(PEERS_VENV)/bin/python -m pip install --quiet torch==2.14.1 torch-geometric==2.8.1 numpy scipy pyyaml \
		trimesh tqdm importlib_resources meshcat
	$(PEERS_VENV)/bin/python -m pip install --quiet --no-deps cgn-pytorch==0.4.3
	@touch $(PEERS_STAMP)

peers: $(PEERS_STAMP)
	$(PEERS_VENV)/bin/python systems/contact_graspnet_worker.py --threads 1 --check

clean:
	rm -rf $(VENV) $(PEERS_VENV) demo_output build *.egg-info
