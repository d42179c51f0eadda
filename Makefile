# satexp -- build the C99 core, its cffi binding, and install the package.
#   make            library + binding + editable install (puts `satexp` on PATH)
#   make test       the test suite (the README's test command)
#   make sanitize   rebuild the binding with -fsanitize=address,undefined and run the tests
#   make valgrind   C driver and test suite under valgrind
PYTHON ?= python3
CC ?= cc
CSTD = -std=c99 -Wall -Wextra -Wpedantic -Werror
CFLAGS ?= -O2
# IEEE-754 as written: no FMA contraction, so the C core and the numpy
# reference perform the same operations and agree bit for bit.
FPFLAGS = -ffp-contract=off
SRC = $(wildcard csrc/sx_*.c)
OBJ = $(patsubst csrc/%.c,build/%.o,$(SRC))
LIB = build/libsatexp.a

.PHONY: all lib binding install test sanitize valgrind clean bench

all: install

lib: $(LIB)

build/%.o: csrc/%.c csrc/satexp.h csrc/sx_internal.h
	@mkdir -p build
	$(CC) $(CSTD) $(CFLAGS) $(FPFLAGS) -fPIC -c $< -o $@

$(LIB): $(OBJ)
	ar rcs $@ $^

build/sx_driver: csrc/tests/sx_driver.c $(LIB)
	$(CC) $(CSTD) $(CFLAGS) $(FPFLAGS) -Icsrc $< $(LIB) -lm -o $@

binding: $(LIB)
	@$(PYTHON) -c "import cffi" 2>/dev/null || $(PYTHON) -m pip install -q "cffi>=1.17"
	SATEXP_CFLAGS="$(CSTD) $(CFLAGS) $(FPFLAGS)" $(PYTHON) src/satexp/_build_ffi.py

install: binding
	@$(PYTHON) -c "import numpy, cffi, rerun, rich, setuptools, wheel" 2>/dev/null || $(PYTHON) -m pip install -q "numpy>=1.26" "cffi>=1.17" "rerun-sdk==0.41.0" "rich>=13" "setuptools>=68" wheel
	$(PYTHON) -m pip install -q --no-build-isolation --no-deps -e .
	@command -v pyenv >/dev/null 2>&1 && pyenv rehash || true

test: install
	@$(PYTHON) -c "import pytest, xdist, scipy, control, pyarrow" 2>/dev/null || $(PYTHON) -m pip install -q "pytest>=8" "pytest-xdist>=3" "scipy>=1.11" "control>=0.10" "pyarrow>=14"
	$(PYTHON) -m pytest -q -n 2

bench: lib
	$(PYTHON) benchmarks/bench_core.py

sanitize:
	$(MAKE) clean
	$(MAKE) binding CFLAGS="-O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=all" SATEXP_LDFLAGS="-fsanitize=address,undefined"
	ASAN_OPTIONS=detect_leaks=0 LD_PRELOAD="$$($(CC) -print-file-name=libasan.so) $$($(CC) -print-file-name=libubsan.so)" \
	  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 $(PYTHON) -m pytest -q -x
	$(MAKE) clean
	$(MAKE) binding

valgrind: build/sx_driver
	valgrind --error-exitcode=1 --leak-check=full ./build/sx_driver
	PYTHONMALLOC=malloc valgrind --error-exitcode=1 --suppressions=tools/python.supp --errors-for-leak-kinds=definite --leak-check=no \
	  $(PYTHON) -m pytest -q -x -m "not slow" -p no:cacheprovider

clean:
	rm -rf build src/satexp/_sx*.so src/satexp/_sx*.c src/satexp/_sx*.o
