# phomo: the only entry a user needs.
#   make demo    the main job (runs setup and the build first): out/demo/
#   make test    every test suite: C++ (ctest) and Python (pytest) (runs setup and the build first)
#   make setup   install system packages (Debian) and the Python venv; idempotent
#   make         build everything into build/ (tools in build/bin/)
#   make install PREFIX=DIR   the tools, the core library and headers, CMake and pkg-config files
#   make bench   benchmarks (timings are printed, never asserted)
#   make bench-compare   phomo's alignment against ViSP's and OpenCV's (installs libvisp-dev)
SHELL := /bin/bash
BUILD ?= build
JOBS ?= $(shell nproc)
VENV ?= .venv
CMAKE_FLAGS ?=
WERROR ?= OFF
PREFIX ?= /usr/local

APT_PACKAGES := build-essential cmake ninja-build pkg-config git \
  libeigen3-dev libopencv-dev liblcm-dev liblcm-bin libglib2.0-dev \
  libmujoco-dev libosmesa6-dev libgtest-dev nlohmann-json3-dev libyaml-cpp-dev libcli11-dev libtinyxml2-dev libpng-dev \
  python3 python3-venv python3-pip iproute2 systemd clang libclang-rt-14-dev \
  liblcm-java libjchart2d-java default-jdk-headless qemu-user

.PHONY: all build install lcm-spy-types lcm-spy setup setup-apt setup-venv setup-compare test test-cpp test-py test-sanitize bench bench-compare clean demo tune-example fuzz study study-zeros

all: build

# the Python module (phomo_core) with the venv's interpreter and pybind11, once make setup made
# them (asked when the recipe runs: make test runs setup first, in the same make)
PY_FLAGS = $$(if [ -x $(VENV)/bin/pybind11-config ]; then echo -DPython_EXECUTABLE=$(abspath $(VENV))/bin/python \
  -Dpybind11_DIR=$$($(VENV)/bin/pybind11-config --cmakedir); fi)

build:
	cmake -S . -B $(BUILD) -G Ninja -DPHOMO_WERROR=$(WERROR) $(PY_FLAGS) $(CMAKE_FLAGS) > /dev/null
	cmake --build $(BUILD) -j $(JOBS)
	@if [ -d $(VENV) ]; then site=$$($(VENV)/bin/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])') && \
	  echo "$(abspath $(BUILD))/python" > "$$site/phomo_build.pth"; fi
	@if [ ! -f $(BUILD)/assets/LICENSE.txt ] || [ tools/examples/natural_textures.py -nt $(BUILD)/assets/LICENSE.txt ]; then \
	  if [ -x $(VENV)/bin/python ]; then $(VENV)/bin/python tools/examples/natural_textures.py $(BUILD)/assets; \
	  else echo "note: no $(VENV) yet (make setup): the natural textures are not written"; fi; fi


setup: setup-apt setup-venv

# lcm-spy with phomo's message types: build/java/phomo_lcmtypes.jar, then the spy itself
lcm-spy-types: build
	cmake --build $(BUILD) --target phomo_lcm_java
lcm-spy: lcm-spy-types
	BUILD=$(BUILD) tools/lcm_spy.sh $(LCM_URL)

install: build
	cmake --install "$(BUILD)" --prefix "$$(realpath -m -- "$(PREFIX)")"

# the Debian packages of $(1) that are missing, installed (sudo unless root)
define apt_install
	@missing=$$(for p in $(1); do dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q "install ok installed" || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  echo "installing: $$missing"; \
	  SUDO=$$([ "$$(id -u)" -eq 0 ] || echo sudo); \
	  $$SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -qq && \
	  $$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing; \
	else echo "system packages: all present"; fi
endef

setup-apt:
	$(call apt_install,$(APT_PACKAGES))

# the comparison's own dependency (ViSP), never the product's
setup-compare: setup
	$(call apt_install,libvisp-dev)

setup-venv: $(VENV)/.stamp

$(VENV)/.stamp: requirements.txt host/pyproject.toml
	python3 -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q -r requirements.txt
	$(VENV)/bin/pip install -q -e host
	touch $@

# test and demo run the (idempotent, quick when done) set-up first: two commands on a fresh machine
test: setup build
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS)
	PHOMO_BUILD=$(abspath $(BUILD)) $(VENV)/bin/python -m pytest -q tests

bench: build
	$(BUILD)/bin/phomo-bench
	$(BUILD)/bin/phomo-sim --render-bench
	BUILD=$(BUILD) tools/latency_bench.sh

# phomo's alignment against ViSP's template trackers and OpenCV's ECC on the same frames
# (docs/validation.md), in a build of its own (build-compare/): the product's build has no ViSP
COMPARE_BUILD ?= build-compare
bench-compare: setup-compare
	cmake -S . -B $(COMPARE_BUILD) -G Ninja -DPHOMO_COMPARE=ON $(CMAKE_FLAGS) > /dev/null
	cmake --build $(COMPARE_BUILD) -j $(JOBS) --target phomo-compare
	@if [ ! -f $(BUILD)/assets/astronaut.pgm ]; then $(VENV)/bin/python tools/examples/natural_textures.py $(BUILD)/assets; fi
	for t in astronaut gravel brick; do PHOMO_ASSETS=$(BUILD)/assets $(COMPARE_BUILD)/bin/phomo-compare --texture $(BUILD)/assets/$$t.pgm; done

# phomo-tune on the thesis's symmetric rectangle (docs/method.md): out/tune-rect/
tune-example: build
	$(VENV)/bin/python tools/examples/rectangle.py out/tune-rect
	for rs in 1 2 3; do $(BUILD)/bin/phomo-tune out/tune-rect/rect.pgm --camera out/tune-rect/cam.yml \
	  --rs $$rs --out out/tune-rect/rs$$rs > /dev/null; done
	$(VENV)/bin/phomo-plot tune out/tune-rect/rs1 out/tune-rect/rs2 out/tune-rect/rs3 > /dev/null
	@echo "figures and tune.json in out/tune-rect/rs{1,2,3}/"

# The main job: simulator + controller + logger in lockstep until convergence (out/demo/).
demo: setup build
	BUILD=$(BUILD) PY=$(VENV)/bin/python tools/demo.sh

# Convergence studies (long: the default 1.5-2 min per 243-start spec on this machine, docs/results.md Run time; every method of every spec: hours)
STUDY_JOBS ?= $(JOBS)
STUDIES ?= thesis-4dof-texture thesis-4dof-blocks 6dof-texture 6dof-texture-near 4dof-gravel \
  6dof-451-astronaut 6dof-451-gravel 6dof-451-coffee 6dof-451-rocket 6dof-451-texture5 \
  6dof-451-grass 6dof-451-texture9 6dof-451-brick 6dof-tilted-gravel
study: build
	for s in $(STUDIES); do \
	  $(BUILD)/bin/phomo-study --spec studies/$$s.yml --out out/study/$$s --jobs $(STUDY_JOBS) || exit 1; \
	  $(VENV)/bin/phomo-plot study out/study/$$s > /dev/null || exit 1; done
	python3 tools/study_table.py $(addprefix out/study/,$(STUDIES)) | tee out/study/tables.md

# The taught patch's wrong-zero search on every shipped scene's texture (docs/results.md; about
# 3 CPU-s a start, 16 starts a texture: 8-10 min on two cores)
ZERO_SCENES ?= painting blocks brick coffee grass gravel rocket texture5 texture9 target-astronaut target-grass
ZERO_RUNS ?= 16
study-zeros: build
	@mkdir -p out/zeros
	printf '%s\n' $(ZERO_SCENES) | xargs -P $(JOBS) -I{} sh -c \
	  '$(BUILD)/bin/phomo-zeros studies/{}.scene.yml --runs $(ZERO_RUNS) --json out/zeros/{}.json > out/zeros/{}.md'
	@head -2 out/zeros/painting.md; for s in $(ZERO_SCENES); do tail -1 out/zeros/$$s.md; done | tee out/zeros/table.md

# The C++ tests under AddressSanitizer + UndefinedBehaviorSanitizer (own build directory)
SAN_BUILD ?= build-asan
test-sanitize:
	cmake -S . -B $(SAN_BUILD) -G Ninja -DPHOMO_SANITIZE=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPHOMO_WERROR=$(WERROR) > /dev/null
	cmake --build $(SAN_BUILD) -j $(JOBS)
	@[ -f $(SAN_BUILD)/assets/LICENSE.txt ] || $(VENV)/bin/python tools/examples/natural_textures.py $(SAN_BUILD)/assets
	cd $(SAN_BUILD) && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 LSAN_OPTIONS=suppressions=$(abspath tests/lsan.supp) \
	  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 ctest --output-on-failure -j $(JOBS)

# libFuzzer, bounded time each: image messages through the controller's per-frame path,
# and LCM logs through the log reader
FUZZ_SECONDS ?= 60
fuzz:
	cmake -S . -B build-fuzz -G Ninja -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DPHOMO_FUZZ=ON \
	  -DCMAKE_BUILD_TYPE=RelWithDebInfo > /dev/null
	cmake --build build-fuzz --target fuzz_image fuzz_log
	$(VENV)/bin/python tests/fuzz/make_corpus.py build-fuzz/corpus build-fuzz/python build-fuzz/corpus-log
	build-fuzz/bin/fuzz_image -max_total_time=$(FUZZ_SECONDS) -rss_limit_mb=4096 -artifact_prefix=build-fuzz/ build-fuzz/corpus
	build-fuzz/bin/fuzz_log -max_total_time=$(FUZZ_SECONDS) -rss_limit_mb=4096 -timeout=10 -artifact_prefix=build-fuzz/ build-fuzz/corpus-log

clean:
	rm -rf $(BUILD) build-fuzz $(SAN_BUILD) $(COMPARE_BUILD)
