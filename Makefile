# The two commands of the README: `make run` (the whole system on this machine) and `make test`.
# Both create .venv on first use and reinstall only when pyproject.toml changes.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
DURATION ?= 60
STAMP := $(VENV)/.installed-$(shell cat pyproject.toml | cksum | cut -d' ' -f1)

MODELS := runs/models/gesture.json runs/models/force.json

.PHONY: setup run test lint bench image deploy-test

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev,ml]'
	rm -f $(VENV)/.installed-*
	touch $@

setup: $(STAMP)

# the hand tracker's models, trained once on a synthetic cued session (seconds)
runs/models/%.json: | setup
	$(BIN)/myolink train $* --out $@ > /dev/null

run: setup $(MODELS)
	$(BIN)/myolink up --duration $(DURATION)

test: setup
	$(BIN)/ruff check .
	$(BIN)/pytest

# the container image, from Debian packages and this project's wheels (no image registry)
image: setup
	PYTHON=$(BIN)/python deploy/container/build-image.sh

# compose.yaml for real: image, router + one container per service, the main job, teardown (root)
deploy-test: setup
	$(BIN)/pytest -m containers -s tests/deploy

lint: setup
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

bench: setup
	$(BIN)/myolink bench transport --json
	$(BIN)/myolink bench hand --json
	$(BIN)/myolink bench robot --json
