# Two commands on a fresh machine with Python 3.11 and make: `make demo`, `make test`.
# Both create .venv and install the dependencies on first use, at the exact versions of
# constraints.txt (pyproject.toml declares ranges, as a library does); `make test` also
# installs Debian's chromium (for the browser test of the HTML reports) when missing.
# The install compiles policies/_portable.c (the portable forward pass's element-wise steps)
# with the machine's C compiler; without one it goes on, and numpy computes the same bits.

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: demo test test-lowest bench install browser clean docs

$(STAMP): pyproject.toml constraints.txt Makefile src/clearance/policies/_portable.c
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	@# pygame and pygame-ce both install the package pygame/; clearance (like gymnasium >= 1.3)
	@# uses pygame-ce, so a pygame left in an older .venv is removed before they can clash.
	-$(BIN)/python -m pip uninstall --quiet --yes pygame 2>/dev/null
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e ".[dev,train,ray,onnx,parquet,mujoco,highway]" -c constraints.txt
	touch $(STAMP)

install: $(STAMP)

browser:
	@command -v chromium >/dev/null 2>&1 || { $(SUDO) apt-get update -q && \
	  DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -q chromium; }

# The demo's exit code is its decision (0 approve, 1 reject, 3 continue); only bad input (2)
# or a runtime failure (4) makes `make demo` fail.
demo: $(STAMP)
	@code=0; $(BIN)/clearance demo || code=$$?; \
	echo "clearance exit code $$code (0 approve, 1 reject, 3 continue)"; \
	[ $$code -ne 2 ] && [ $$code -ne 4 ]

# The sources are byte-compiled first: where PYTHONDONTWRITEBYTECODE is set (CI images often set
# it), every process the suite starts would otherwise compile each module it imports again.
test: $(STAMP) browser
	$(BIN)/python -m ruff check
	$(BIN)/python -m mypy
	$(BIN)/python -m compileall -q -j 0 src tests > /dev/null
	$(BIN)/python -m pytest -q -n auto --dist loadfile

# The suite on the lowest versions pyproject.toml admits (not part of `make test`: a second
# environment to build; run it when a lower bound moves).
test-lowest: browser
	test -x .venv-lowest/bin/python || $(PYTHON) -m venv .venv-lowest
	-.venv-lowest/bin/python -m pip uninstall --quiet --yes pygame 2>/dev/null
	.venv-lowest/bin/python -m pip install --quiet --disable-pip-version-check -e ".[dev,train,ray,onnx,parquet,mujoco,highway]" -c constraints-lowest.txt
	.venv-lowest/bin/python -m pytest -q -n auto --dist loadfile

# The documentation site (docs/, mkdocs-material + mkdocstrings) into site/, warnings as errors.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

bench: $(STAMP)
	$(BIN)/python bench/oc.py
	$(BIN)/python bench/throughput.py

clean:
	rm -rf $(VENV) .venv-lowest .pytest_cache .hypothesis test-artifacts site
