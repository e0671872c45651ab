# Thin wrappers over dev.sh (which creates .venv and installs the project when needed).
.PHONY: install demo test test-slow lint format bench study report clean

install:
	bash dev.sh install

demo:
	bash dev.sh demo

test:
	bash dev.sh test

test-slow:
	bash dev.sh test -m slow

lint:
	bash dev.sh lint

format: install
	.venv/bin/ruff check --fix . && .venv/bin/ruff format .

bench:
	bash dev.sh bench

study:
	bash dev.sh study

report: install
	.venv/bin/python tools/reports.py

clean:
	rm -rf outputs .pytest_cache .ruff_cache
