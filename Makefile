# RobotWorks: `make run` (jog console on a virtual board) and `make test` set everything up.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PARAMS ?= shared_params.json

PORT ?=
TARGET ?= unix

.PHONY: run test test-board test-pico bench bench-board bench-pico bench-anchors console flash demo \
	vboard firmware clean

include tools/boards.mk

$(STAMP): requirements.txt pyproject.toml
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --disable-pip-version-check -r requirements.txt
	$(BIN)/python -m pip install -q --disable-pip-version-check --no-build-isolation --no-deps -e .
	@touch $(STAMP)

venv: $(STAMP)

run: $(STAMP)
	$(BIN)/python -m host console --params $(PARAMS)

console: $(STAMP)
	$(BIN)/python -m host console --params $(PARAMS) $(if $(PORT),--port $(PORT))

vboard: $(STAMP) $(if $(filter pico,$(TARGET)),firmware) $(if $(filter qemu,$(TARGET)),$(QEMU_ELF))
	$(BIN)/python -m host vboard --params $(PARAMS) --target $(TARGET)

flash: $(STAMP)
	@test -n "$(PORT)" || { echo "usage: make flash PORT=/dev/ttyACM0" >&2; exit 2; }
	$(BIN)/python -m host flash --port $(PORT) --params $(PARAMS)

demo: $(STAMP)
	$(BIN)/python -m host demo --params $(PARAMS)

# the board builds first (their toolchain is installed as root, else named): a test that needs
# them fails rather than skips, but a missing toolchain should say so once, up front
test: $(STAMP) firmware boards
	$(BIN)/python -m pytest -q

# the virtual-board tests (vboard, console, stream, tasks) against the qemu board, all of them
test-board: $(STAMP) boards
	ROBOTWORKS_TEST_BOARD=all $(BIN)/python -m pytest -q tests/test_board_vboard.py tests/test_board_console.py \
		tests/test_qemu_memory.py

# The Pico image (docs/board.md): MicroPython v1.28.0's rp2 port with the firmware frozen in,
# and rp2040js (pinned in pico/package-lock.json) for the emulated Pico that runs it
PICO_UF2 := build/robotworks-pico.uf2
PICO_NODE := build/pico/node/.installed
$(PICO_UF2): $(wildcard firmware/*.py) shared_params.json boards/manifest.py boards/rp2/manifest.py boards/rp2/build.sh
	boards/rp2/build.sh $@

$(PICO_NODE): pico/package.json pico/package-lock.json
	tools/toolchain.sh node
	mkdir -p $(dir $@)
	cp pico/package.json pico/package-lock.json $(dir $@)
	cd $(dir $@) && npm ci --no-audit --no-fund --loglevel=error
	@touch $@

firmware: $(PICO_UF2) $(PICO_NODE)

# every Pico test (make test runs the smoke set, tests/test_pico.py)
test-pico: $(STAMP) firmware
	$(BIN)/python -m pytest -q -m "pico_full or not pico_full" tests/test_pico.py tests/test_pico_full.py

bench-pico: $(STAMP) firmware
	$(BIN)/python -m host.bench_pico

bench: $(STAMP)
	$(BIN)/python -m host.bench $(if $(PORT),--port $(PORT))

# bench/ on the qemu board (the firmware frozen in) under -icount: instructions per call,
# bytes, the firmware's share of each period (bench/qemu_load.py)
bench-board: $(STAMP) $(QEMU_ELF) $(QEMU_FROZEN_ELF)
	$(BIN)/python -m host.bench --target qemu

# optional: Robotics Toolbox in a venv of its own, so the pinned test venv stays as it is
ANCHORS := .venv-anchors
$(ANCHORS)/.installed: pyproject.toml
	@test -x $(ANCHORS)/bin/python || $(PY) -m venv $(ANCHORS)
	$(ANCHORS)/bin/python -m pip install -q --disable-pip-version-check roboticstoolbox-python==1.5.0
	@touch $@

bench-anchors: $(STAMP) $(ANCHORS)/.installed
	PYTHONPATH=. $(ANCHORS)/bin/python bench/anchors_rtb.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .hypothesis
