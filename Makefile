# Two commands do all set-up on a fresh machine: `make run` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test serve install clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet -e '.[test,ray]'
	touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	$(BIN)/traffic-rules validate --summary scenarios/il_train scenarios/rl_train scenarios/test
	$(BIN)/traffic-rules simulate scenarios/test/test-000.json --policy baseline --runs 3
	$(BIN)/traffic-rules simulate scenarios/test/test-000.json --policy expert --runs 3
	$(BIN)/traffic-rules simulate scenarios/test/test-000.json --policy il=models/il --runs 3

serve: $(STAMP)
	$(BIN)/traffic-rules serve

test: $(STAMP)
	$(BIN)/python -m pytest -q

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis
