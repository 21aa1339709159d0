# Two commands for a fresh clone:   make demo   |   make test
# Both create .venv and install the CPU build of torch first (pip finds torch==2.13.0 on
# this machine's disk; an unpinned torch would pull a multi-GB CUDA build).
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
TORCH_SPEC ?= torch==2.13.0

.PHONY: setup test demo clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q "$(TORCH_SPEC)"
	$(PY) -m pip install -q -e '.[test,data]'
	touch $@

setup: $(VENV)/.installed

test: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(PY) -m pytest -q -n 2

demo: setup
	mkdir -p demo-out
	$(VENV)/bin/rsfix correct samples/rs_sample.mp4 -o demo-out/corrected.mp4 --force
	$(PY) scripts/before_after.py samples/rs_sample.mp4 demo-out/corrected.mp4 \
		--truth samples/gs_sample.mp4 -o demo-out/before_after.png

clean:
	rm -rf $(VENV) demo-out
