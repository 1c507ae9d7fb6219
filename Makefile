# lime_sim: `make demo` and `make test` set themselves up first (idempotent, fast when done).
PY := .venv/bin/python
export MPLBACKEND := Agg

.PHONY: setup demo test lint bench clean help

help:
	@echo "make demo   - set up, then run the demo (writes a run folder and prints where)"
	@echo "make test   - set up, then ruff + the fast test suite"
	@echo "make bench  - the perf benchmarks (JSON lines)"
	@echo "make lint   - ruff"

setup:
	@bash scripts/setup.sh

demo: setup
	$(PY) -m lime_sim.cli.main demo

lint: setup
	.venv/bin/ruff check lime_sim tests scripts

test: setup lint
	$(PY) -m pytest -p no:cacheprovider

bench: setup
	$(PY) -m lime_sim.cli.main perf render
	$(PY) -m lime_sim.cli.main perf policy

clean:
	rm -rf .venv .pytest_cache .ruff_cache
