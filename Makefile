# Quick start: `make demo` and `make test` work on a fresh clone.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed

.PHONY: install demo test fmus bench leakcheck reproduce clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test,dask]'
	touch $(STAMP)

install: $(STAMP)

fmus: $(STAMP)
	$(BIN)/legcosim build-fmus

demo: $(STAMP)
	$(BIN)/legcosim run diagrams/case1_muscle.yaml --set force.F=50 --out out/demo --force
	$(BIN)/legcosim plot out/demo --signals hip.x,ref.x hip.z,ref.z "hip.x - ref.x,hip.z - ref.z" --unit - - mm \
		--title "case1_muscle, F = 50 N from t = 0.3 s: hip (solid) and reference (dashed)" -o out/demo/hip.png
	@echo "traces: out/demo/traces.parquet   figure: out/demo/hip.png"

test: $(STAMP) fmus
	$(BIN)/python -m pytest

bench: $(STAMP) fmus
	$(BIN)/python bench/motor_loop.py
	$(BIN)/python bench/diagrams.py
	$(BIN)/python bench/fmu_muscle.py

leakcheck: fmus
	sh fmus/leakcheck.sh

reproduce: $(STAMP)
	$(BIN)/legcosim reproduce --out report

clean:
	rm -rf out fmus/build .pytest_cache
