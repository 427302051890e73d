# Two commands do everything: `make demo` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
export MUJOCO_GL ?= egl

.PHONY: demo test lint typecheck pytest bench clean

# The venv is rebuilt when the build files change; the stamp records which extras it holds.
# An editable install does not place ikservo.pth (it lets gymnasium.make take the env's plain id
# with no import, see sim/env/gym_hook.py), so it is copied into the venv. The numba kernels are
# compiled into their cache right after installing (sim/warmup.py says so in one line), so the
# first run does not wait half a minute in silence.
$(BIN)/.installed: pyproject.toml setup.py sim/env/ikservo.pth
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	cp sim/env/ikservo.pth "$$($(BIN)/python -c 'import sysconfig; print(sysconfig.get_path("purelib"))')"
	$(BIN)/python -m sim.warmup
	touch $@

# The default scenario: a circle at 0.25 m/s. Each demo writes a new run folder,
# runs/circle/<UTC time>-<id>/{metrics.json,recording.rrd,scenario.toml,ikservo-run.json},
# and points runs/circle/latest at it.
demo: $(BIN)/.installed
	$(BIN)/ikservo run circle

test: $(BIN)/.installed lint typecheck pytest

lint: $(BIN)/.installed
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

typecheck: $(BIN)/.installed
	$(BIN)/mypy

pytest: $(BIN)/.installed
	$(BIN)/pytest -q

# Every benchmark (figures as ratios against baselines measured in the same run); the README's
# performance section is rewritten from them by `$(BIN)/python benchmarks/readme.py`. The bench
# extra holds the peer that benchmarks/ik_peers.py measures the closed form against (EAIK).
bench: $(BIN)/.installed
	$(BIN)/python -m pip install --quiet -e '.[test,bench]'
	for b in benchmarks/[!_]*.py; do [ $$b = benchmarks/readme.py ] || $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .mypy_cache .ruff_cache .hypothesis runs
