# lime_sim: `make demo` and `make test` set themselves up first (idempotent, fast when done).
PY := .venv/bin/python
export MPLBACKEND := Agg

.PHONY: setup demo test lint typecheck docs bench clean help
# the whole package is type-checked in `make test` (imports of third-party packages followed silently)
TYPED := lime_sim

help:
	@echo "make demo   - set up, then run the demo (writes a run folder and prints where)"
	@echo "make test   - set up, then ruff + the fast test suite"
	@echo "make bench  - the perf benchmarks (JSON lines)"
	@echo "make lint   - ruff and lint-imports (the layer contracts)"
	@echo "make typecheck - mypy on the whole package (part of make test)"
	@echo "make docs   - build the documentation site (mkdocs --strict: a broken link fails; part of make test)"

setup:
	@bash scripts/setup.sh

demo: setup
	$(PY) -m lime_sim.cli.main demo

lint: setup
	.venv/bin/ruff check lime_sim tests scripts examples
	.venv/bin/lint-imports

typecheck: setup
	.venv/bin/mypy --follow-imports=silent $(TYPED)

docs: setup
	NO_MKDOCS_2_WARNING=1 .venv/bin/mkdocs build --strict --quiet --site-dir .site

test: setup lint typecheck docs
	$(PY) -m pytest -p no:cacheprovider

bench: setup
	$(PY) -m lime_sim.cli.main perf render
	$(PY) -m lime_sim.cli.main perf policy

clean:
	rm -rf .venv .pytest_cache .ruff_cache .site
