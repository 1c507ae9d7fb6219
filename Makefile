# lime_sim: `make demo` and `make test` set themselves up first (idempotent, fast when done).
PY := .venv/bin/python
export MPLBACKEND := Agg

.PHONY: setup demo test lint typecheck bench clean help
# the packages the issue-17 redesign touched, type-checked in `make test` (imports followed silently)
TYPED := lime_sim/embodiment lime_sim/registry.py lime_sim/cli/options.py lime_sim/tasks/worker.py \
	lime_sim/tasks/episode.py lime_sim/tasks/components.py lime_sim/tasks/config.py lime_sim/train/data.py \
	lime_sim/tasks/task.py lime_sim/tasks/nav_task.py lime_sim/gym/envs.py

help:
	@echo "make demo   - set up, then run the demo (writes a run folder and prints where)"
	@echo "make test   - set up, then ruff + the fast test suite"
	@echo "make bench  - the perf benchmarks (JSON lines)"
	@echo "make lint   - ruff"
	@echo "make typecheck - mypy on the typed packages (part of make test)"

setup:
	@bash scripts/setup.sh

demo: setup
	$(PY) -m lime_sim.cli.main demo

lint: setup
	.venv/bin/ruff check lime_sim tests scripts

typecheck: setup
	.venv/bin/mypy --follow-imports=silent $(TYPED)

test: setup lint typecheck
	$(PY) -m pytest -p no:cacheprovider

bench: setup
	$(PY) -m lime_sim.cli.main perf render
	$(PY) -m lime_sim.cli.main perf policy

clean:
	rm -rf .venv .pytest_cache .ruff_cache
