# satexp -- build the C99 core, its cffi binding, and install the package.
#   make            library + binding + editable install (puts `satexp` on PATH)
#   make test       the test suite (the README's test command)
#   make sanitize   rebuild the binding with -fsanitize=address,undefined and run the tests
#   make valgrind   C driver and test suite under valgrind
PYTHON ?= python3
CC ?= cc
CSTD = -std=c99 -Wall -Wextra -Wpedantic -Wswitch-enum -Werror
CFLAGS ?= -O2
# IEEE-754 as written: no FMA contraction, so the C core and the numpy
# reference perform the same operations and agree bit for bit.
FPFLAGS = -ffp-contract=off
SRC = $(wildcard csrc/sx_*.c)
OBJ = $(patsubst csrc/%.c,build/%.o,$(SRC))
LIB = build/libsatexp.a

.PHONY: all lib binding install test sanitize valgrind check-tree clean bench realtime

all: install

lib: $(LIB)

build/%.o: csrc/%.c csrc/satexp.h csrc/sx_internal.h
	@mkdir -p build
	$(CC) $(CSTD) $(CFLAGS) $(FPFLAGS) -fPIC -c $< -o $@

$(LIB): $(OBJ)
	ar rcs $@ $^

build/sx_driver: csrc/tests/sx_driver.c $(LIB)
	$(CC) $(CSTD) $(CFLAGS) $(FPFLAGS) -Icsrc $< $(LIB) -lm -o $@

# The real-time loop of examples/realtime/ (docs/realtime.md): the core and
# sx_rt.c under the same -Werror set; `satexp rt` builds the same on the spot.
realtime: build/sx_rt

build/sx_rt: examples/realtime/sx_rt.c $(LIB)
	$(CC) $(CSTD) $(CFLAGS) $(FPFLAGS) -Icsrc $< $(LIB) -lm -o $@
	@echo "built $@ -- a case file: satexp rt pendulum --case nn --write-case build/case.bin; then: $@ build/case.bin --seconds 10"

# One build path: the core is compiled once, into $(LIB), with the full -Werror
# set; the binding compiles only cffi's glue and links $(LIB) (SATEXP_CORE_LIB),
# leaving ONE extension module, src/satexp/_sx.*.so.  (`pip install .` without
# make compiles csrc/ itself through setup.py's cffi_modules.)
binding: $(LIB)
	@$(PYTHON) -c "import cffi" 2>/dev/null || $(PYTHON) -m pip install -q --root-user-action=ignore --disable-pip-version-check "cffi>=1.17"
	SATEXP_CORE_LIB=$(LIB) SATEXP_CFLAGS="$(CSTD) $(CFLAGS) $(FPFLAGS)" $(PYTHON) src/satexp/engines/_build_ffi.py

install: binding
	@$(PYTHON) -c "import numpy, cffi, rerun, rich, optuna, casadi, scipy, jinja2, markdown, matplotlib, fmpy, setuptools, wheel" 2>/dev/null || $(PYTHON) -m pip install -q --root-user-action=ignore --disable-pip-version-check "numpy>=1.26" "cffi>=1.17" "rerun-sdk==0.41.0" "rich>=13" "optuna>=3.6" "casadi>=3.6" "scipy>=1.11" "jinja2>=3.1" "markdown>=3.5" "matplotlib>=3.8" "fmpy>=0.3.20" "setuptools>=68" wheel
	SATEXP_PREBUILT=1 $(PYTHON) -m pip install -q --root-user-action=ignore --disable-pip-version-check --no-build-isolation --no-deps -e .
	@command -v pyenv >/dev/null 2>&1 && pyenv rehash || true

test: install
	@$(PYTHON) -c "import pytest, xdist, scipy, control, pyarrow, dask, distributed, hypothesis, importlinter, fmpy" 2>/dev/null || $(PYTHON) -m pip install -q --root-user-action=ignore --disable-pip-version-check "pytest>=8" "pytest-xdist>=3" "scipy>=1.11" "control>=0.10" "pyarrow>=14" "dask>=2024.1" "distributed>=2024.1" "hypothesis>=6" "fmpy>=0.3.20" "import-linter>=2.1"
	$(PYTHON) -m pytest -q -n 2

bench: lib
	$(PYTHON) benchmarks/bench_core.py

# The sanitizer and valgrind runs use a copy of the tree under build/ so the
# normal build stays as it is; the suite runs there on short horizons
# (SATEXP_TEST_SHORT=1), the C driver on full ones.
CHECK_TREE = build/check-tree
ASAN_ENV = ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  LD_PRELOAD="$$($(CC) -print-file-name=libasan.so) $$($(CC) -print-file-name=libubsan.so)"
SANFLAGS = -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=all

check-tree:
	rm -rf $(CHECK_TREE) && mkdir -p $(CHECK_TREE)
	tar --exclude=./build --exclude=./runs --exclude='*.so' --exclude=__pycache__ -cf - . | tar -xf - -C $(CHECK_TREE)

sanitize: check-tree
	$(MAKE) -C $(CHECK_TREE) binding build/sx_driver CFLAGS="$(SANFLAGS)" SATEXP_LDFLAGS="-fsanitize=address,undefined"
	$(CHECK_TREE)/build/sx_driver
	cd $(CHECK_TREE) && $(ASAN_ENV) SATEXP_TEST_SHORT=1 PYTHONPATH=src $(PYTHON) -m pytest -q -x -p no:cacheprovider

valgrind: check-tree
	$(MAKE) -C $(CHECK_TREE) binding build/sx_driver CFLAGS="-O2 -g"
	valgrind -q --error-exitcode=1 --leak-check=full --errors-for-leak-kinds=all $(CHECK_TREE)/build/sx_driver
	cd $(CHECK_TREE) && SATEXP_TEST_SHORT=1 PYTHONPATH=src PYTHONMALLOC=malloc valgrind -q --error-exitcode=1 \
	  --suppressions=tools/python.supp --leak-check=no \
	  "$$($(PYTHON) -c 'import sys; print(sys.executable)')" -m pytest -q -x -p no:cacheprovider

clean:
	rm -rf build src/satexp/_sx*.so src/satexp/_sx*.c src/satexp/_sx*.o
