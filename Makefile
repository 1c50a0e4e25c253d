# quasivel: `make paper` reproduces the paper's Cases 1-3; `make test` runs the test suite.
# Both create the virtual environment .venv on first use; nothing is installed by hand.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
OUT    ?= results/paper
# The compiled kernel's cache: quasivel itself picks ~/.cache/quasivel/numba (or $$NUMBA_CACHE_DIR if set),
# the same directory however it is started (src/quasivel/_cache.py).
export MPLBACKEND ?= Agg

.PHONY: paper test docs bench clean venv

$(BIN)/activate:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# The stamp files re-install when pyproject.toml changes.
$(VENV)/.installed: pyproject.toml | $(BIN)/activate
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/activate
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@ $(VENV)/.installed

$(VENV)/.installed-docs: pyproject.toml | $(BIN)/activate
	$(BIN)/python -m pip install --quiet -e '.[docs]'
	touch $@ $(VENV)/.installed

venv: $(VENV)/.installed

paper: $(VENV)/.installed
	$(BIN)/quasivel paper --out $(OUT)

# `quasivel warmup` compiles every entry of the engine first, one worker process per core, so
# the pytest workers (one per core, pytest-xdist, each test file on one worker) load it from the
# cache instead of compiling the same entry side by side.
test: $(VENV)/.installed-test
	bash scripts/install_browser.sh
	$(BIN)/quasivel warmup
	$(BIN)/python -m pytest -q -n auto --dist loadfile

# The documentation site into docs/_build/html: any Sphinx warning fails it (-W, nitpicky -n),
# the tutorial notebooks are executed (docs/conf.py).
docs: $(VENV)/.installed-docs
	$(BIN)/sphinx-build -E -W --keep-going -n -q -b html docs docs/_build/html

bench: $(VENV)/.installed-test
	$(BIN)/python benchmarks/cold.py
	$(BIN)/python benchmarks/run.py
	$(BIN)/python benchmarks/ros2.py
	$(BIN)/python benchmarks/guidance.py

clean:
	rm -rf $(VENV) .numba_cache results build dist src/*.egg-info
