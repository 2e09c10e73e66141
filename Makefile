# The two commands of the README, and their parts. Every target sets up .venv/
# first (scripts/setup.sh: idempotent, a no-op when nothing changed).
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: setup demo test lint bench clean

setup:
	@bash scripts/setup.sh

demo: setup
	@$(VENV)/bin/dmv-sched demo

test: setup
	@bash scripts/test.sh

lint: setup
	@$(VENV)/bin/ruff check . && $(VENV)/bin/ruff format --check .

bench: setup
	@for b in bench/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf build install log
