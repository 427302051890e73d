# Two commands do everything: `make demo` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
export MUJOCO_GL ?= egl

# What the venvs install. `requirements.lock` pins every package (with hashes) of the runtime and
# the test, bench and distributed extras; `requirements-rl.lock` adds the rl and gp extras, all but
# torch and its CUDA wheels (torch: see the README). `make lock` rewrites both with uv (pinned
# here), to the newest versions the pyproject ranges allow. pip reads them: installing needs no uv.
LOCK    := requirements.lock
RL_LOCK := requirements-rl.lock
UV      := .tools/bin/uv
UV_VERSION := 0.13.15
COMPILE := $(UV) pip compile pyproject.toml --quiet --universal --python-version 3.11 \
           --custom-compile-command 'make lock'
# Packages of the rl lock that come with torch's PyPI build (GPU wheels of several GB).
TORCH_BUILD := sed -nE 's/^(torch|triton|nvidia-[a-z0-9-]+|cuda-[a-z0-9-]+)==.*/\1/p'
TORCH_PIN   := \# installed apart, by make rl: 
# The torch the rl lock is resolved with: the CPU build these machines hold on disk (stable-baselines3
# 2.9 ran with it); PyPI's default Linux build of a newer torch brings several GB of CUDA wheels.
TORCH_VERSION := 2.13.0

.PHONY: demo test lint typecheck pytest bench pictures lock test-latest rl learn clean

# INSTALL=lock (the default): exactly the locked versions, nothing resolved; the venv is made anew
# when the lock or the build files change, so it holds the locked set and nothing else.
# INSTALL=ranges (`make test-latest`): the newest versions the pyproject ranges allow, no lock.
INSTALL ?= lock
ifeq ($(INSTALL),ranges)
install_deps = $(BIN)/python -m pip install --quiet --upgrade pip && \
               $(BIN)/python -m pip install --quiet -e '.[test,bench,distributed]'
else
install_deps = $(BIN)/python -m pip install --quiet --require-hashes --no-deps -r $(LOCK) && \
               $(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
endif

# The numba kernels are compiled into their cache right after installing (sim/warmup.py says so
# in one line), so the first run does not wait two minutes in silence.
$(BIN)/.installed: pyproject.toml $(LOCK)
	rm -rf $(VENV)
	$(PYTHON) -m venv $(VENV)
	$(install_deps)
	$(BIN)/python -m pip check
	$(BIN)/python -m ikservo.sim.warmup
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
# extra (EAIK, the peer that benchmarks/ik_peers.py measures the closed form against) is in the lock.
# Not here: learn.py (`make learn`, hours) and versions.py (it needs another checkout: --baseline).
bench: $(BIN)/.installed
	for b in benchmarks/[!_]*.py; do case $$b in */readme.py|*/pictures.py|*/learn.py|*/versions.py) continue;; esac; \
	  $(BIN)/python $$b || exit 1; done

# The README's pictures (docs/images/), from fresh runs of the shipped scenarios: the recordings in
# Rerun's web viewer in a headless Chromium (Debian: apt-get install -y chromium), ikservo report's
# PNGs, the anti-windup comparison, the reach env's frame. About 2 minutes.
pictures: $(BIN)/.installed
	$(BIN)/python benchmarks/pictures.py

# examples/reach_sb3.py: the rl extra from its lock, over the test venv. torch first, by version,
# from what pip finds (on these machines a CPU build on disk; elsewhere PyPI's default build).
rl: $(BIN)/.installed
	$(BIN)/python -m pip install --quiet "$$(sed -n 's/^$(TORCH_PIN)//p' $(RL_LOCK) | cut -d' ' -f1)"
	$(BIN)/python -m pip install --quiet --require-hashes --no-deps -r $(RL_LOCK)
	$(BIN)/python -m pip check

# The README's learning curves (SAC + HER, benchmarks/learn.py): docs/data/learn_<id>.csv and
# docs/images/learn_<id>.png per id, with the seeds and budgets the README states. Hours of CPU on
# 2 cores (about 70 env steps/s per seed on a quiet core); the rl extra first.
learn: rl
	nice $(BIN)/python benchmarks/learn.py ikservo/PumaReach-v1 --steps 20000 --eval-every 2000 --seeds 0 1 2 --jobs 3
	nice $(BIN)/python benchmarks/learn.py ikservo/PumaReach-v0 --steps 100000 --eval-every 5000 --seeds 0
	nice $(BIN)/python benchmarks/learn.py ikservo/PumaPoseReach-v0 --steps 30000 --eval-every 3000 --seeds 0

# A dependency bump: `make lock`, then `make test` (re-record the golden files if only the toolchain
# moved them: .venv/bin/python -m tests.sim.golden.record), and commit the three together.
lock: $(UV)
	$(COMPILE) --generate-hashes --upgrade --extra test --extra bench --extra distributed -o $(LOCK)
	echo 'torch==$(TORCH_VERSION)' > .tools/torch.txt
	$(COMPILE) --upgrade --all-extras -c $(LOCK) -c .tools/torch.txt --no-annotate -o .tools/rl-all.txt
	$(COMPILE) --generate-hashes --upgrade --all-extras -c $(LOCK) -c .tools/torch.txt -o $(RL_LOCK) \
	  $$($(TORCH_BUILD) .tools/rl-all.txt | sed 's/^/--no-emit-package /')
	grep '^torch==' .tools/rl-all.txt | sed 's/^/$(TORCH_PIN)/' >> $(RL_LOCK)

$(UV):
	$(PYTHON) -m venv .tools
	.tools/bin/python -m pip install --quiet uv==$(UV_VERSION)

# The check against the registry's newest: a venv from the pyproject ranges (not the lock) and the
# whole suite. It is how a bump that needs work shows before a user meets it. Its numba cache is
# its own, so the two venvs' kernels never mix.
test-latest:
	NUMBA_CACHE_DIR=$(CURDIR)/.venv-latest/numba-cache IKSERVO_UNLOCKED=1 \
	  $(MAKE) test VENV=.venv-latest INSTALL=ranges

clean:
	rm -rf $(VENV) .venv-latest .tools build *.egg-info .pytest_cache .mypy_cache .ruff_cache .hypothesis runs
