# predguard: one command does all the set-up on a fresh machine.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
TORCH   := torch==2.13.0
WORKERS ?= 2
# Shared libraries the SUMO wheels (libsumo, netconvert) load from the system, and the Debian
# packages that hold them; installed only where one is missing (a bare Debian/Ubuntu image).
SYS_LIBS := libGL.so.1 libX11.so.6 libXext.so.6 libXrender.so.1 libatomic.so.1 libexpat.so.1
SYS_PKGS := libgl1 libx11-6 libxext6 libxrender1 libatomic1 libexpat1
# A C compiler builds the ensemble's native inference kernels (predictors/grip/fast/native.py).
CC_PKGS  := gcc libc6-dev
# Debian's python3 creates venvs only with python3-venv (ensurepip).
VENV_PKGS := python3-venv
SUDO    := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: venv sysdeps demo test bench lint clean

venv: $(STAMP)

sysdeps:
	@missing=""; for lib in $(SYS_LIBS); do \
	  ldconfig -p | grep -q "$$lib" || missing="$$missing $$lib"; done; \
	pkgs=""; [ -n "$$missing" ] && pkgs="$(SYS_PKGS)"; \
	command -v cc >/dev/null || command -v gcc >/dev/null || { missing="$$missing cc"; pkgs="$$pkgs $(CC_PKGS)"; }; \
	test -x $(BIN)/python || $(PY) -c "import ensurepip" 2>/dev/null || { missing="$$missing ensurepip"; pkgs="$$pkgs $(VENV_PKGS)"; }; \
	if [ -n "$$missing" ]; then \
	  echo "installing system packages for:$$missing"; \
	  $(SUDO) apt-get update -qq && \
	  $(SUDO) apt-get install -y -qq --no-install-recommends $$pkgs; \
	fi

$(STAMP): pyproject.toml | sysdeps
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet $(TORCH)
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/python -m sim.cli.demo

test: $(STAMP)
	$(BIN)/python -m pytest -n $(WORKERS) -q

bench: $(STAMP)
	$(BIN)/python -m bench.run --out logs/bench.json

lint: $(STAMP)
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

clean:
	rm -rf $(VENV) build *.egg-info
