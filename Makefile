PY := .venv/bin/python
PIP := .venv/bin/pip
STAMP := .venv/.installed

.PHONY: install test lint format demo bench clean

$(STAMP): pyproject.toml
	test -d .venv || python3 -m venv .venv
	$(PIP) install -q --upgrade pip
	$(PIP) install -q torch==2.14.1 torchvision==0.29.1
	$(PIP) install -q -e ".[train,test]"
	touch $(STAMP)

install: $(STAMP)

TEST_WORKERS ?= 2

test: $(STAMP)
	$(PY) -m pytest -n $(TEST_WORKERS) --dist worksteal

lint: $(STAMP)
	.venv/bin/ruff check .
	.venv/bin/ruff format --check .

format: $(STAMP)
	.venv/bin/ruff format .
	.venv/bin/ruff check --fix .

demo: $(STAMP)
	$(PY) -m evaluate.demo

bench: $(STAMP)
	status=0; for b in bench/*.py; do [ $$b = bench/common.py ] || $(PY) $$b || status=1; done; exit $$status

clean:
	rm -rf demo data build .pytest_cache
