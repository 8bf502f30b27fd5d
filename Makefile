# tofgate - top-level entry points. `make run` and `make test` do the whole set-up on a fresh
# Debian 12 machine (as root): packages (scripts/deps.sh), configure, build.
BUILD_DIR ?= build
CMAKE_BUILD_TYPE ?= RelWithDebInfo
CMAKE_FLAGS ?=
JOBS ?= $(shell nproc 2>/dev/null || echo 2)
XVFB := xvfb-run -a -s "-screen 0 1600x1000x24"
# ccache across checkouts: paths taken relative to this checkout and no working directory in
# the hash, so a fresh clone in another folder (CI) reuses the cache of earlier builds.
export CCACHE_BASEDIR ?= $(CURDIR)
export CCACHE_NOHASHDIR ?= 1

FUZZ_SECONDS ?= 60
# The real data beside the checkout (../shared/data/real), as CMake's TOFGATE_SHARED_DATA_DIR.
TOFGATE_SHARED_DATA ?= $(abspath $(CURDIR)/../shared/data/real)

.PHONY: all deps configure build run test fuzz bench soak package clean

all: build

deps:
	@bash scripts/deps.sh

$(BUILD_DIR)/build.ninja:
	@bash scripts/deps.sh
	cmake -S . -B $(BUILD_DIR) -G Ninja -DCMAKE_BUILD_TYPE=$(CMAKE_BUILD_TYPE) $(CMAKE_FLAGS)

configure: deps $(BUILD_DIR)/build.ninja

build: configure
	cmake --build $(BUILD_DIR) -j $(JOBS)

run: build
	@if [ -z "$$DISPLAY" ] && [ -z "$$WAYLAND_DISPLAY" ]; then \
	  echo "tofgate: no display (DISPLAY is not set), so the workstation window cannot open."; \
	  echo "Run it headless instead:"; \
	  echo "  xvfb-run -a -s '-screen 0 1600x1000x24' $(BUILD_DIR)/app/tofgate --source sim --screenshot tofgate.png --quit-after 5"; \
	  echo "  $(BUILD_DIR)/app/tofgate-cli simulate rec --seconds 20 && $(BUILD_DIR)/app/tofgate-cli signals rec --out signals.csv"; \
	else \
	  $(BUILD_DIR)/app/tofgate --source sim; \
	fi

# On a failure the failing assertions once more at the end (a CI log shows its head and tail).
test: build
	cd $(BUILD_DIR) && ctest --output-on-failure -j $(JOBS) --timeout 1500 || { \
	  echo "== failed assertions (Testing/Temporary/LastTest.log) =="; \
	  grep -E -A3 '^FAIL!|: Failure$$' Testing/Temporary/LastTest.log | cut -c1-300 | head -80; exit 1; }
	bash scripts/fuzz.sh $(BUILD_DIR) test

# libFuzzer targets (clang-14, ASan + UBSan) for every parser, FUZZ_SECONDS each.
fuzz: build
	bash scripts/fuzz.sh $(BUILD_DIR) $(FUZZ_SECONDS)

bench: build
	$(BUILD_DIR)/bench/tofgate_bench --benchmark_min_time=0.5
	@for seed in 1 3; do \
	  $(BUILD_DIR)/app/tofgate-cli simulate-pair $(BUILD_DIR)/bench_pair$$seed --seed $$seed >/dev/null && \
	  TOFGATE_BENCH_PAIR=$(BUILD_DIR)/bench_pair$$seed OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 \
	    $(BUILD_DIR)/bench/tofgate_bench_registration || exit 1; \
	done
	$(BUILD_DIR)/bench/tofgate_bench_tracker
	OMP_NUM_THREADS=1 $(BUILD_DIR)/bench/tofgate_bench_prediction $(TOFGATE_SHARED_DATA)/extmarker
	OMP_NUM_THREADS=1 $(BUILD_DIR)/bench/tofgate_bench_setup
	$(BUILD_DIR)/bench/tofgate_bench_recording
	$(BUILD_DIR)/bench/tofgate_bench_faults
	@if [ -n "$$DISPLAY" ]; then $(BUILD_DIR)/bench/tofgate_bench_display; \
	else $(XVFB) $(BUILD_DIR)/bench/tofgate_bench_display; fi

# Soak (issue 16 §5): 60 camera minutes of 30 fps through engine, gating, recorder and gate
# stream at 2x real time (30 min), then the workstation under Xvfb for 10 minutes.
SOAK_MINUTES ?= 60
SOAK_GUI_SECONDS ?= 600
soak: build
	$(BUILD_DIR)/tests/tofgate_soak --minutes $(SOAK_MINUTES) --speed 2 --dir $(BUILD_DIR)/soak_recordings
	bash scripts/soak_gui.sh $(BUILD_DIR) $(SOAK_GUI_SECONDS) 120

# The release .deb and its -dbgsym .ddeb in $(BUILD_DIR), checked by lintian and run from an
# extracted root (scripts/package_test.sh; ctest runs the same as package_install).
package: build
	bash scripts/package_test.sh $(BUILD_DIR)

clean:
	rm -rf $(BUILD_DIR)
