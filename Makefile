# Two commands do all the set-up: `make train` (the main job) and `make test` (the test suite).
# Both create or reuse the virtual environment at .venv and install the project into it.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
# The CPU build of torch is the default; set TORCH_SPEC (e.g. TORCH_SPEC=torch) for another build.
TORCH_SPEC ?= torch==2.13.0
STAMP := $(VENV)/.ggik-installed

# glibc returns large buffers to the OS and page-faults them back on every step; keeping them
# mapped saves up to 40 % of CPU time in PyTorch (see benchmarks/README.md).
export MALLOC_MMAP_THRESHOLD_ ?= 1073741824
export MALLOC_TRIM_THRESHOLD_ ?= 1073741824

.PHONY: install train test lint bench

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip || true
	$(PY) -c "import torch" 2>/dev/null || $(PY) -m pip install "$(TORCH_SPEC)"
	$(PY) -m pip install -e ".[dev]"
	touch $(STAMP)

train: $(STAMP)
	$(PY) -m ggik.train $(ARGS)

test: $(STAMP)
	$(PY) -m pytest $(ARGS)

lint: $(STAMP)
	$(PY) -m ruff check ggik tests benchmarks
	$(PY) -m ruff format --check ggik tests benchmarks
