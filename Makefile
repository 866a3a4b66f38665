# Two commands on a fresh machine: `make demo` (the main job) and `make test` (the suite).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
OUT ?= out

.PHONY: install demo test test-fast lint bench clean

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[all,test]"
	touch $@

install: $(BIN)/.installed

demo: install
	$(BIN)/pru-upr compare --out $(OUT)/compare

lint: install
	$(BIN)/ruff check src tests bench
	$(BIN)/mypy src

test: install lint
	$(BIN)/python -m pytest

# The inner loop: lint and the tests marked fast (tests/conftest.py: FAST_FILES), under 2 minutes.
test-fast: install lint
	$(BIN)/python -m pytest -m "fast and not slow and not browser" -q

bench: install
	$(BIN)/python bench/bench.py

clean:
	rm -rf $(VENV) $(OUT) artifacts .pytest_cache
