# The project's two front-door commands, `make demo` and `make test`. Both create .venv on a fresh
# machine and install into it exactly what uv.lock pins (versions and hashes), so a fresh clone next
# month gets what CI tested today. uv itself comes from PyPI, pinned by hash in requirements/uv.txt,
# into .tools/ (apart from .venv, which `uv sync` keeps exactly to the lock).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
TOOLS := .tools
UV := $(TOOLS)/bin/uv
FUZZ_N ?= 10000

# uv: never download a Python (use $(PYTHON)); the project's environment is $(VENV).
export UV_PYTHON_DOWNLOADS := never
export UV_PROJECT_ENVIRONMENT := $(VENV)

.PHONY: demo test install install-dev lint typecheck pytest fuzz bench warmup anchors bench-anchors lock \
	test-latest clean

$(UV): requirements/uv.txt
	$(PYTHON) -m venv $(TOOLS)
	$(TOOLS)/bin/python -m pip install --quiet --disable-pip-version-check --require-hashes --no-deps \
		-r requirements/uv.txt
	touch $@

# Stamp files so that a second `make` does not reinstall unless the lock or pyproject.toml changed.
# --locked refuses a uv.lock that no longer matches pyproject.toml (run `make lock`). Every extra but
# `anchors` (Open3D, 0.9 GB, for measuring only: `make anchors`).
EXTRAS := --all-extras --no-extra anchors
$(VENV)/.installed: uv.lock pyproject.toml | $(UV)
	$(UV) sync --locked $(EXTRAS) --no-dev --python $(PYTHON) --quiet
	touch $@

$(VENV)/.installed-dev: uv.lock pyproject.toml | $(UV)
	$(UV) sync --locked $(EXTRAS) --python $(PYTHON) --quiet
	touch $(VENV)/.installed $@

install: $(VENV)/.installed
install-dev: $(VENV)/.installed-dev

# `deixis warmup` first: it compiles the numba kernels once (about 7 s after an install), so that the
# demo, and every command after it, loads them from the cache instead.
demo: install
	$(BIN)/deixis warmup
	$(BIN)/deixis demo

warmup: install
	$(BIN)/deixis warmup

lint: install-dev
	$(BIN)/ruff check src tests scripts
	$(BIN)/ruff format --check src tests scripts

typecheck: install-dev
	$(BIN)/mypy

pytest: install-dev
	$(BIN)/python -m pytest

test: lint typecheck pytest

# A seeded campaign of mutated inputs through every reader; prints the counts (docs/FORMATS.md).
fuzz: install-dev
	$(BIN)/python scripts/fuzz_readers.py --n $(FUZZ_N)

bench: install
	$(BIN)/deixis bench

# The speed anchors (docs/PERCEPTION.md): Open3D in its own environment, .venv-anchors, from the same
# lock. Needs Debian's libusb-1.0-0 and libgomp1 (apt-get install -y libusb-1.0-0 libgomp1). Never part
# of `make test` or CI.
ANCHORS_VENV := .venv-anchors
$(ANCHORS_VENV)/.installed: uv.lock pyproject.toml | $(UV)
	UV_PROJECT_ENVIRONMENT=$(ANCHORS_VENV) $(UV) sync --locked --all-extras --no-dev --python $(PYTHON) --quiet
	touch $@

anchors: $(ANCHORS_VENV)/.installed

bench-anchors: anchors
	$(ANCHORS_VENV)/bin/deixis warmup
	$(ANCHORS_VENV)/bin/deixis bench perception --anchor open3d

# Regenerate uv.lock at the newest releases pyproject.toml's bounds allow. Commit the result.
lock: $(UV)
	$(UV) lock --upgrade --python $(PYTHON)

# The newest allowed releases, not the lock, in a separate environment: catches upstream changes early
# (not part of CI, which tests the lock).
test-latest: $(UV)
	rm -rf .venv-latest
	$(UV) venv .venv-latest --python $(PYTHON) --quiet
	$(UV) pip install --python .venv-latest/bin/python --upgrade --quiet -e '.[all]' --group dev
	.venv-latest/bin/ruff check src tests scripts
	.venv-latest/bin/mypy
	.venv-latest/bin/python -m pytest

clean:
	rm -rf $(VENV) $(TOOLS) .venv-latest $(ANCHORS_VENV) demo-output .pytest_cache .mypy_cache .ruff_cache
