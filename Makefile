# Two commands: `make book` and `make test`. Both create .venv from environment.lock if needed.
SHELL := /bin/bash
.SHELLFLAGS := -eo pipefail -c
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
UV = UV_PYTHON=$(PY) $(VENV)/bin/uv pip
FIDELITY ?= full
# JOBS: chapters executed at once; empty: build.py's default (cores + 1)
JOBS ?=
# NAME, PARAMS, FIDELITY and JOBS reach build.py as environment variables, never pasted into a shell
# command line (a value may hold quotes, spaces or shell syntax; build.py reads and checks it).
# $(value ...): make does not expand "$(...)" inside them either.
override NAME := $(value NAME)
override PARAMS := $(value PARAMS)
override FIDELITY := $(value FIDELITY)
override JOBS := $(value JOBS)
export FIDELITY JOBS NAME PARAMS
export MPLBACKEND := Agg
# one BLAS/OpenMP thread per process: the test workers and the book's kernels already run in
# parallel on every core, and BLAS threads on top of them spin against each other
export OPENBLAS_NUM_THREADS ?= 1
export OMP_NUM_THREADS ?= 1
export MKL_NUM_THREADS ?= 1
export PYDEVD_DISABLE_FILE_VALIDATION := 1

.PHONY: book test chapter quick-book benchmark env clean lock browser pdf latex

env: $(STAMP)

# (Re)create the environment when it is absent or the lock changed.
$(STAMP): environment.lock pyproject.toml
	@echo "== creating $(VENV) from environment.lock"
	rm -rf $(VENV)
	$(PYTHON) -m venv $(VENV)
	# uv (its version pinned in the lock) installs the lock's wheels in parallel: ~30 s where pip took
	# 80-150 s on this machine; pip only bootstraps it. Bytecode is compiled at install, as pip does:
	# where PYTHONDONTWRITEBYTECODE is set, every process would otherwise compile every module it imports
	$(PY) -m pip install --quiet --disable-pip-version-check "$$(grep -E '^uv==' environment.lock)"
	$(UV) install --quiet --no-deps --compile-bytecode --requirement environment.lock
	$(UV) install --quiet --no-deps --no-build-isolation --editable .
	$(PY) -m ipykernel install --sys-prefix --name python3 --display-name "Python 3" >/dev/null
	$(UV) check --quiet
	touch $(STAMP)

book: $(STAMP)
	$(PY) book/_tools/build.py --fidelity "$$FIDELITY" $${JOBS:+--jobs "$$JOBS"} --params-env PARAMS

quick-book: $(STAMP)
	$(PY) book/_tools/build.py --fidelity quick $${JOBS:+--jobs "$$JOBS"} --params-env PARAMS

# make chapter NAME=solo-flyer PARAMS="gamma_speed=[1, 5] k_max=20"
chapter: $(STAMP)
	@test -n "$$NAME" || { echo 'usage: make chapter NAME=<chapter> PARAMS="name=value ..."'; exit 2; }
	$(PY) book/_tools/build.py --fidelity "$$FIDELITY" $${JOBS:+--jobs "$$JOBS"} --only "$$NAME" --params-env PARAMS

test: $(STAMP) browser
	$(PY) -m pytest -q --durations=15 -n $${TEST_WORKERS:-2}

# Headless Chromium for tests/test_browser.py (Debian packages), installed only when absent.
CHROMIUM ?= /usr/bin/chromium
browser:
	@if [ ! -x "$(CHROMIUM)" ] || ! command -v chromedriver >/dev/null; then \
	  echo "== installing chromium and chromium-driver (apt-get)"; \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq chromium chromium-driver >/dev/null; \
	fi

# The whole book as one PDF (XeLaTeX), from the executed notebooks of `make book`: _build/book.pdf.
# TeX (Debian: texlive-xetex, texlive-latex-extra, latexmk, fonts-freefont-otf) is installed only when absent.
pdf: $(STAMP) latex
	$(PY) book/_tools/build.py --fidelity "$$FIDELITY" $${JOBS:+--jobs "$$JOBS"} --pdf

latex:
	@if ! command -v xelatex >/dev/null || ! command -v latexmk >/dev/null || ! fc-list | grep -q FreeSerif; then \
	  echo "== installing XeLaTeX (apt-get)"; \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends \
	    texlive-xetex texlive-latex-extra texlive-fonts-recommended latexmk fonts-freefont-otf poppler-utils >/dev/null; \
	fi

# make benchmark [NAMES="leader batch"] [VS=/path/to/other/src]: run the timing scripts and record their
# output in tests/benchmarks/results/ (the book's Performance page is generated from those files)
override NAMES := $(value NAMES)
override VS := $(value VS)
export NAMES VS
benchmark: $(STAMP)
	$(PY) tests/benchmarks/run_benchmarks.py --record $${VS:+--vs "$$VS"} --names-env NAMES

# Regenerate the lock from the declared dependencies (pyproject.toml), in a scratch venv.
lock:
	rm -rf /tmp/ff-lock-venv && $(PYTHON) -m venv /tmp/ff-lock-venv
	/tmp/ff-lock-venv/bin/pip install --quiet ".[book,test]" setuptools wheel uv
	{ echo "# Exact pins for the flapping-formations environment (Python 3.11)."; \
	  echo "# Regenerate: make lock (see README.md)."; \
	  /tmp/ff-lock-venv/bin/pip freeze --all --exclude-editable | grep -v -i -E '^(pip|flapping-formations)=='; } > environment.lock

clean:
	rm -rf _build
