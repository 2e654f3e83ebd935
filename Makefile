# pdemesh: `make study` runs the default study, `make test` runs the test suite.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: venv study test bench lint clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]' --config-settings editable_mode=compat
	touch $(STAMP)

venv: $(STAMP)

study: $(STAMP)
	$(VENV)/bin/pdemesh run studies/container.toml
	@echo "report: results/container/report.html"

# two pytest workers (this machine has two cores); a module's tests stay on one worker, so
# its module-scoped fixtures (a solved optimum, a CalculiX run) are built once
test: $(STAMP)
	$(PY) -m pytest -q -n 2 --dist loadscope

bench: $(STAMP)
	$(PY) -m benchmarks

lint: $(STAMP)
	$(PY) -m ruff check .

clean:
	rm -rf $(VENV) build *.egg-info
