# Two commands on a fresh machine: `make demo` and `make test`. Both run `make setup` first.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
EXTRAS := export,video,sweep,test

.PHONY: setup demo test test-slow bench pictures clean

NODE_STAMP := node_modules/.installed

setup: $(STAMP) $(NODE_STAMP)

# Re-install only when the project's own dependency list changed (idempotent, quick otherwise).
$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[$(EXTRAS)]"
	@touch $(STAMP)

# three.js for the viewer, gltf-validator and playwright-core for the tests, pinned by package-lock.json.
# Re-installed only when package.json or the lock changed; skipped (with a note) where npm is missing.
$(NODE_STAMP): package.json package-lock.json
	@if command -v npm >/dev/null 2>&1; then \
		npm ci --no-audit --no-fund --loglevel=error && touch $(NODE_STAMP); \
	else echo "npm not found: the viewer and its browser tests need Node.js (apt-get install nodejs npm)"; fi

demo: setup
	$(VENV)/bin/spacetime solve examples/particle.toml --out out/particle
	@echo "Wrote out/particle/motion.json, report.txt and plot.svg"

test: setup
	$(PY) -m pytest -q

test-slow: setup
	$(PY) -m pytest -q -m slow

# The README's picture, made by the project itself: solve an example, render a strip of frames.
PICTURE_SCENE ?= examples/luxo-jump.toml
pictures: setup
	$(VENV)/bin/spacetime solve $(PICTURE_SCENE) --out out/picture --quiet
	$(VENV)/bin/spacetime render out/picture --strip docs/look-at-it.png --frames 6

bench: setup
	$(PY) benchmarks/run.py

clean:
	rm -rf $(VENV) out .pytest_cache node_modules
