# boards.mk - MicroPython builds of the board's kind (included by the Makefile; docs/board.md).
#
#   build/qemu/firmware.elf         the qemu board: MicroPython's bare-metal qemu port for QEMU's
#                                   mps2-an385, ARMv6-M (the RP2040's instruction set), single
#                                   precision, littlefs flash, sim/ frozen in (boards/qemu).
#                                   For the firmware suite, `vboard --target qemu`, the memory
#                                   tests and `make bench-board`.
#   build/qemu-frozen/firmware.elf  the same with the firmware frozen in (boards/manifest.py):
#                                   the memory figure of a frozen build.
#   build/unix-f32/micropython      the unix port with single-precision floats: the firmware
#                                   suite in single precision, fast (64-bit objects, big heap).
#
# Each is rebuilt only when its inputs change. Sources: the vendored tarball, else a pinned
# git clone (tools/micropython-src.sh).
MPY_VERSION := 1.28.0
MPY_SHA256 := 123b9118100381becb3414903e6a7c87a420dc7db2c15c7cdd5f3b8780c57482
VENDOR ?= ../shared/vendor
MPY_SRC := build/micropython-$(MPY_VERSION)
MPY_CROSS := $(MPY_SRC)/mpy-cross/build/mpy-cross
NOLIB := build/no-micropython-lib/README.md
JOBS ?= 2
QEMU_ELF := build/qemu/firmware.elf
QEMU_FROZEN_ELF := build/qemu-frozen/firmware.elf
UNIX_F32 := build/unix-f32/micropython
QEMU_INPUTS := $(wildcard boards/qemu/*) $(wildcard sim/*.py) $(wildcard bench/board*.py) bench/benchkit.py

# a quiet sub-make: its log goes to build/NAME.log, shown when it fails
define quiet
	@mkdir -p build
	@echo "building $(1) (log: build/$(1).log)"
	@$(2) > build/$(1).log 2>&1 || { tail -40 build/$(1).log; exit 1; }
endef

.PHONY: boards qemu unix-f32 toolchain-qemu

boards: qemu unix-f32
qemu: $(QEMU_ELF) $(QEMU_FROZEN_ELF)
unix-f32: $(UNIX_F32)

toolchain-qemu:
	@tools/toolchain.sh arm qemu

$(MPY_SRC)/.unpacked: tools/micropython-src.sh
	@mkdir -p build
	tools/micropython-src.sh $(VENDOR)/micropython-$(MPY_VERSION)-src.tar.gz $(MPY_SHA256) $(MPY_SRC)
	@touch $@

$(NOLIB):
	@mkdir -p $(dir $@)
	@echo "No micropython-lib: the board manifests require() nothing." > $@

$(MPY_CROSS): $(MPY_SRC)/.unpacked
	$(call quiet,mpy-cross,$(MAKE) -C $(MPY_SRC)/mpy-cross -j$(JOBS))
	@touch $@

QEMU_MAKE = $(MAKE) -C $(MPY_SRC)/ports/qemu -j$(JOBS) BOARD=RWQEMU BOARD_DIR=$(abspath boards/qemu) \
	MPY_LIB_DIR=$(abspath $(dir $(NOLIB))) MICROPY_MPYCROSS=$(abspath $(MPY_CROSS)) CSUPEROPT=-O2

# MicroPython's make does not rebuild objects when the board's flags change: a build whose
# mpconfigboard.mk differs from the one it was made with starts from scratch
define flags_fresh
	@if ! cmp -s boards/qemu/mpconfigboard.mk $(1)/.mpconfigboard.mk; then \
		rm -rf $(1); mkdir -p $(1); cp boards/qemu/mpconfigboard.mk $(1)/.mpconfigboard.mk; fi
endef

$(QEMU_ELF): $(MPY_CROSS) $(NOLIB) $(QEMU_INPUTS) | toolchain-qemu
	$(call flags_fresh,build/qemu)
	$(call quiet,qemu,$(QEMU_MAKE) BUILD=$(abspath build/qemu) FROZEN_MANIFEST=$(abspath boards/qemu/manifest.py))
	@touch $@

$(QEMU_FROZEN_ELF): $(MPY_CROSS) $(NOLIB) $(QEMU_INPUTS) boards/manifest.py $(wildcard firmware/*.py) | toolchain-qemu
	$(call flags_fresh,build/qemu-frozen)
	$(call quiet,qemu-frozen,$(QEMU_MAKE) BUILD=$(abspath build/qemu-frozen) FROZEN_MANIFEST=$(abspath boards/qemu/manifest_frozen.py))
	@touch $@

$(UNIX_F32): $(MPY_CROSS)
	$(call quiet,unix-f32,$(MAKE) -C $(MPY_SRC)/ports/unix -j$(JOBS) VARIANT=standard BUILD=$(abspath build/unix-f32) \
		MICROPY_MPYCROSS=$(abspath $(MPY_CROSS)) FROZEN_MANIFEST= MICROPY_PY_FFI=0 MICROPY_PY_BTREE=0 \
		MICROPY_PY_SSL=0 MICROPY_VFS_FAT=0 CFLAGS_EXTRA=-DMICROPY_FLOAT_IMPL=MICROPY_FLOAT_IMPL_FLOAT)
	@touch $@
