# envlight — the two set-up commands of the README are `make demo` and `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: install demo test lint bench clean

$(BIN)/envlight: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
# setuptools' note on every editable build ("Editable installation.", a warning about folders
# named like the package) is filtered by its message; every other build warning still shows
	PYTHONWARNINGS="$${PYTHONWARNINGS:+$$PYTHONWARNINGS,}ignore:Editable installation" $(BIN)/pip install --quiet -e '.[test]'
	# bytecode now: where PYTHONDONTWRITEBYTECODE is set, every run would recompile (~50 ms)
	$(BIN)/python -m compileall -q envlight
	touch $@

install: $(BIN)/envlight

# Install, then run the main job on a bundled sample panorama.
demo: install
	$(BIN)/envlight run fixtures/corpus/sunrise.exr -o demo-out
	@echo "demo: see demo-out/sunrise/ (lights.json, overlay.jpg, ...)"

# Install, then run the test suite.
test: install
	$(BIN)/python -m pytest -q

lint: install
	$(BIN)/ruff check envlight tests benchmarks

bench: install
	$(BIN)/python benchmarks/detect_bench.py

clean:
	rm -rf $(VENV) demo-out .pytest_cache
