# The two commands of the README. Both set up .venv when it is missing (or when pyproject.toml changed).
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
OUT     ?= runs/default
SCENE   ?= configs/scenes/humid_box.toml

.PHONY: run test lint setup clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/hpcevap run $(SCENE) --device best --out $(OUT) --overwrite
	$(BIN)/python -m postprocess.plot_budget $(OUT)
	if [ -f $(OUT)/fields.nc ]; then $(BIN)/python -m postprocess.plot_fields $(OUT); fi
	@echo "outputs and pictures are in $(OUT)/ (diagnostics.nc, fields.nc, budget.png, fields.png)"

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m pytest -q -n auto --dist loadgroup

lint: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) runs .pytest_cache
