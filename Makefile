# One-command set-up: every target below bootstraps .venv from pyproject.toml
# (pinned by constraints.txt) and is quick when nothing changed.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: venv demo test bench clean

venv: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -c constraints.txt -e '.[dev,ray]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/m4 demo

# Two workers (pytest-xdist); tests/conftest.py says which tests go together and in what order.
test: $(STAMP)
	$(BIN)/python -m pytest -x -p no:cacheprovider -n 2 --dist loadgroup --no-loadscope-reorder

bench: $(STAMP)
	@$(BIN)/m4 bench all --json

clean:
	rm -rf $(VENV) runs build *.egg-info
