# The RobotWorks qemu board: MicroPython's qemu port on QEMU's mps2-an385 machine, compiled for
# ARMv6-M (the RP2040's Cortex-M0+ instruction set, which QEMU's Cortex-M3 executes), single
# precision floats, littlefs on a flash of its own (rwqemu.c). Built by the Makefile into
# build/qemu*/ with BOARD_DIR pointing here; MicroPython's sources stay untouched.
QEMU_ARCH = arm
QEMU_MACHINE = mps2-an385

CFLAGS += -mthumb -mcpu=cortex-m0plus -mfloat-abi=soft
CFLAGS += -DQEMU_SOC_MPS2
CFLAGS += -DMICROPY_HW_MCU_NAME='"Cortex-M0+ (ARMv6-M)"'
# native code (@micropython.native/viper, .mpy -march) must be ARMv6-M too
CFLAGS += -DMICROPY_EMIT_THUMB_ARMV7M=0
# the static heap is the most a run may ask for; -append "heap=N" keeps N of it (rwqemu.c)
MICROPY_HEAP_SIZE = 2097152
RW_HEAP_DEFAULT ?= 196608
CFLAGS += -DRW_HEAP_DEFAULT=$(RW_HEAP_DEFAULT)

LDSCRIPT = mcu/arm/mps2.ld

# as MicroPython's rp2 port builds a Pico's firmware: -Os, the VM, map and mpz at -O2 (the
# Makefile passes CSUPEROPT=-O2 for vm.c and gc.c), the VM's computed-goto dispatch (rp2's
# mpconfigport.h; the qemu port leaves it off)
CFLAGS += -DMICROPY_OPT_COMPUTED_GOTO=1
$(BUILD)/py/map.o $(BUILD)/py/mpz.o: CFLAGS += -O2

SRC_BOARD_O = shared/runtime/gchelper_native.o shared/runtime/gchelper_thumb1.o
SRC_C += $(BOARD_DIR)/rwqemu.c

# rwqemu.c takes over these calls of the port's own files
rw_comma := ,
LDFLAGS += $(addprefix -Wl$(rw_comma)--wrap=,uart_init uart_rx_chr uart_rx_any ticks_us ticks_ms \
	mp_hal_delay_us mp_hal_delay_ms gc_init mp_init pyexec_friendly_repl pyexec_raw_repl)

MPY_CROSS_FLAGS += -march=armv6m

MICROPY_VFS_LFS2 = 1
