// rwqemu.c - what the RobotWorks qemu board adds to MicroPython's qemu port (mps2-an385, ARMv6-M).
//
// The port's own sources stay untouched: the linker's --wrap (mpconfigboard.mk) routes a few of
// its calls here. This file gives the board what a Pico's MicroPython has and the bare port
// lacks:
//   - a UART receive interrupt with a 512-byte buffer, Ctrl-C (the interrupt character)
//     raising KeyboardInterrupt in running code, as a Pico's USB CDC does;
//   - sleeps and idle waits that let the host CPU rest (WFI, a timer wakes it) instead of spinning;
//   - ticks_us/ticks_ms from a free-running counter (under -icount shift=3: instructions);
//   - the GC heap size and the board's settings from QEMU's -append line ("heap=N KEY=VALUE");
//   - a 1 MB flash block device (rwqemu.Flash) in RAM, loaded from and written through to a
//     host file over semihosting ("flash=PATH"), so a reset or a new QEMU keeps it;
//   - boot: frozen _boot.py (mounts littlefs), boot.py, then in the friendly REPL _plant.py
//     and main.py, as a board runs main.py after each reset;
//   - rwqemu.host_read/host_append: files on the PC (filling a flash, the plant's trace);
//   - rwqemu.reset(), a hard reset (SYSRESETREQ: QEMU reloads the image, the flash stays;
//     a Ctrl-C not raised yet, and what came after it, is carried to the next boot);
//   - mp_hal_time_ns (littlefs stamps files) from the host's clock.
#include <string.h>

#include "py/runtime.h"
#include "py/mphal.h"
#include "py/gc.h"
#include "py/builtin.h"
#include "py/stream.h"
#include "extmod/vfs.h"
#include "shared/runtime/pyexec.h"
#include "shared/runtime/interrupt_char.h"

// ---------------------------------------------------------------------------- semihosting
#define SYS_OPEN 0x01
#define SYS_CLOSE 0x02
#define SYS_WRITE 0x05
#define SYS_READ 0x06
#define SYS_SEEK 0x0a
#define SYS_FLEN 0x0c
#define SYS_TIME 0x11
#define SYS_GET_CMDLINE 0x15
#define MODE_RB_PLUS 3      // "r+b"
#define MODE_WB_PLUS 7      // "w+b"

static uint32_t semi(uint32_t op, const void *args) {
    register uint32_t r0 __asm__ ("r0") = op;
    register const void *r1 __asm__ ("r1") = args;
    __asm__ __volatile__ ("bkpt 0xAB" : "+r" (r0) : "r" (r1) : "memory");
    return r0;
}

static int host_open(const char *path, uint32_t mode) {
    uint32_t a[3] = {(uint32_t)path, mode, strlen(path)};
    return (int)semi(SYS_OPEN, a);
}

static void host_close(int fd) {
    uint32_t a[1] = {(uint32_t)fd};
    semi(SYS_CLOSE, a);
}

// bytes transferred (semihosting returns the count NOT transferred)
static uint32_t host_rw(uint32_t op, int fd, const void *buf, uint32_t len) {
    uint32_t a[3] = {(uint32_t)fd, (uint32_t)buf, len};
    return len - semi(op, a);
}

static int host_seek(int fd, uint32_t pos) {
    uint32_t a[2] = {(uint32_t)fd, pos};
    return (int)semi(SYS_SEEK, a);
}

static int host_flen(int fd) {
    uint32_t a[1] = {(uint32_t)fd};
    return (int)semi(SYS_FLEN, a);
}

// ---------------------------------------------------------------------------- settings
// QEMU hands the kernel's path and -append's words to SYS_GET_CMDLINE. Words are KEY=VALUE;
// the supervisor writes '%' and ' ' in values as %25 and %20.
static char cmdline[1024];
static bool cmdline_read;

static void read_cmdline(void) {
    if (cmdline_read) {
        return;
    }
    cmdline_read = true;
    uint32_t a[2] = {(uint32_t)cmdline, sizeof(cmdline) - 1};
    if (semi(SYS_GET_CMDLINE, a) != 0) {
        cmdline[0] = 0;
    }
    cmdline[sizeof(cmdline) - 1] = 0;
}

static int hexval(char c) {
    return c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10
           : c >= 'A' && c <= 'F' ? c - 'A' + 10 : -1;
}

// the value of KEY into out (decoded, NUL-terminated); false when KEY is not given
static bool setting(const char *key, char *out, size_t outlen) {
    read_cmdline();
    size_t klen = strlen(key);
    const char *p = cmdline;
    while (*p) {
        while (*p == ' ') {
            p++;
        }
        const char *w = p;
        while (*p && *p != ' ') {
            p++;
        }
        if ((size_t)(p - w) > klen && strncmp(w, key, klen) == 0 && w[klen] == '=') {
            size_t n = 0;
            for (const char *v = w + klen + 1; v < p && n + 1 < outlen; v++) {
                if (*v == '%' && v + 2 < p && hexval(v[1]) >= 0 && hexval(v[2]) >= 0) {
                    out[n++] = (char)(hexval(v[1]) * 16 + hexval(v[2]));
                    v += 2;
                } else {
                    out[n++] = *v;
                }
            }
            out[n] = 0;
            return true;
        }
    }
    return false;
}

// ---------------------------------------------------------------------------- heap
// main.c hands gc_init the whole static heap (MICROPY_HEAP_SIZE, the most any run may ask
// for); "heap=N" keeps the first N bytes of it, RW_HEAP_DEFAULT when not given.
void __real_gc_init(void *start, void *end);
void __wrap_gc_init(void *start, void *end) {
    char v[16];
    uint32_t n = RW_HEAP_DEFAULT;
    if (setting("heap", v, sizeof(v))) {
        n = 0;
        for (const char *c = v; *c >= '0' && *c <= '9'; c++) {
            n = n * 10 + (uint32_t)(*c - '0');
        }
    }
    n &= ~7u;
    if (n >= 16384 && (char *)start + n < (char *)end) {
        end = (char *)start + n;
    }
    __real_gc_init(start, end);
}

// ---------------------------------------------------------------------------- time
// Time comes from the MPS2 FPGA's free-running COUNTER, set to count microseconds (25 MHz /
// 25). It follows QEMU's virtual clock: the PC's clock, or under -icount shift=3 executed
// instructions (125 per µs). The port's ticks.c counts SysTick interrupts instead, which
// QEMU loses while the CPU is busy (0.37 s of 0.77 s measured in a busy loop). Extended to
// 64 bits here: every read, and SysTick each millisecond, see each 32-bit wrap.
#define FPGAIO_COUNTER (*(volatile uint32_t *)0x40028018)
#define FPGAIO_PRESCALE (*(volatile uint32_t *)0x4002801C)
static uint32_t time_hi, time_lo;

static uint64_t now_us(void) {
    uint32_t primask;
    __asm__ volatile ("mrs %0, primask\n cpsid i" : "=r" (primask));
    uint32_t lo = FPGAIO_COUNTER;
    if (lo < time_lo) {
        time_hi++;
    }
    time_lo = lo;
    uint64_t t = ((uint64_t)time_hi << 32) | lo;
    __asm__ volatile ("msr primask, %0" : : "r" (primask));
    return t;
}

static void (*port_systick)(void);

static void systick(void) {
    now_us();
    port_systick();
}

uintptr_t __wrap_ticks_us(void) {
    return (uint32_t)now_us();
}

uintptr_t __wrap_ticks_ms(void) {
    return (uint32_t)(now_us() / 1000);
}

// ---------------------------------------------------------------------------- sleeps
// A wait sleeps (WFI) until a one-shot of the MPS2's CMSDK timer 0 (25 MHz, IRQ 8) ends it,
// or a byte or SysTick comes first; the last few microseconds spin.
typedef struct {
    volatile uint32_t CTRL, VALUE, RELOAD, INTSTATUS;
} timer_t;
#define TIMER0 ((timer_t *)0x40000000)
#define TIMER0_IRQ (8)
#define TIMER_EN (1)
#define TIMER_IRQEN (8)

static void timer0_irq(void) {
    TIMER0->CTRL = 0;
    TIMER0->INTSTATUS = 1;
}

static void sleep_until(mp_uint_t t0, mp_uint_t us) {
    for (;;) {
        mp_uint_t dt = mp_hal_ticks_us() - t0;
        if (dt >= us) {
            return;
        }
        if (us - dt > 20) {
            uint32_t n = (us - dt - 10) * 25;   // QEMU's timer raises nothing with RELOAD 0
            TIMER0->CTRL = 0;
            TIMER0->RELOAD = n;
            TIMER0->VALUE = n;
            TIMER0->CTRL = TIMER_EN | TIMER_IRQEN;
            __asm__ volatile ("wfi");
        }
    }
}

void __wrap_mp_hal_delay_us(mp_uint_t us) {
    sleep_until(mp_hal_ticks_us(), us);
}

void __wrap_mp_hal_delay_ms(mp_uint_t ms) {
    mp_uint_t t0 = mp_hal_ticks_ms();
    do {
        mp_handle_pending(MP_HANDLE_PENDING_CALLBACKS_AND_EXCEPTIONS);   // Ctrl-C ends a sleep
        sleep_until(mp_hal_ticks_us(), 1000);
    } while (mp_hal_ticks_ms() - t0 < ms);
    mp_handle_pending(MP_HANDLE_PENDING_CALLBACKS_AND_EXCEPTIONS);   // one in its last ms too
}

static uint64_t boot_epoch_s;

uint64_t mp_hal_time_ns(void) {
    if (!boot_epoch_s) {
        boot_epoch_s = semi(SYS_TIME, NULL) - mp_hal_ticks_ms() / 1000;
    }
    return (boot_epoch_s * 1000 + mp_hal_ticks_ms()) * 1000000ull;
}

// ---------------------------------------------------------------------------- UART
// CMSDK APB UART0 of the MPS2 (QEMU: cmsdk-apb-uart, receive interrupt = IRQ 0). QEMU holds
// a byte back until the one before was read, so a full buffer here pushes back to the host.
typedef struct {
    volatile uint32_t DATA, STATE, CTRL, INTSTATUS, BAUDDIV;
} uart_t;
#define UART0 ((uart_t *)0x40004000)
#define STATE_RXFULL (2)
#define CTRL_RX_EN (2)
#define CTRL_RX_INTEN (8)
#define INT_RX (2)
#define UART0_RX_IRQ (0)
#define NVIC_ISER (*(volatile uint32_t *)0xE000E100)
#define SCB_VTOR (*(volatile uint32_t *)0xE000ED08)
#define SCB_AIRCR (*(volatile uint32_t *)0xE000ED0C)

#define RX_SIZE (512)
static volatile uint8_t rx_buf[RX_SIZE];
static volatile uint32_t rx_head, rx_tail;   // head: next write (IRQ), tail: next read

// From a reset until a REPL starts, MicroPython sets no interrupt character but while code
// runs (not while main.py compiles): a Ctrl-C then (a tool that stops the firmware right
// after a reset) means "do not run main.py", or stop it as soon as it starts (boot below).
static volatile bool booting = true, boot_interrupted;
static volatile bool starting_main;        // past _boot.py and boot.py: a Ctrl-C may stop code

static uint32_t kbd_at;                    // rx_head when the last Ctrl-C was scheduled

// one received byte: the interrupt character goes to the VM, the rest to the buffer
static void rx_take(int c) {
    if (c == mp_interrupt_char) {
        mp_sched_keyboard_interrupt();
        kbd_at = rx_head;
    } else if (c == 3 && booting) {
        boot_interrupted = true;
        if (starting_main) {
            mp_sched_keyboard_interrupt();  // raised when main.py's first line runs
        }
    } else {
        rx_buf[rx_head % RX_SIZE] = (uint8_t)c;
        rx_head++;
    }
}

// take bytes from the UART while there is room
static void rx_drain(void) {
    while ((UART0->STATE & STATE_RXFULL) && rx_head - rx_tail < RX_SIZE) {
        rx_take(UART0->DATA & 0xff);
    }
}

// Input across a hard reset: the bytes the old firmware had taken into its buffer go with
// it, as on a board (mpremote's own Ctrl-B after its reset command is one of them), but a
// Ctrl-C it never raised and every byte after it, and the byte still in the UART, are the
// sender's next words (mpremote right after `mpremote reset`: Ctrl-C, then Ctrl-A for the
// raw REPL). They are carried to the next boot in RAM past .bss, which neither QEMU's reset
// (it reloads the image's segment) nor the start-up code touches, and the host's later
// bytes wait in QEMU: the receiver is off from rw_reset until uart_init. So they reach the
// new firmware, as a Pico's USB input waits for it. Before, the interrupts stayed on until
// QEMU reset the chip and the old firmware swallowed what came meanwhile.
#define CARRY_MAGIC (0x52574352u)           // "RWCR"
typedef struct {
    uint32_t magic, n;
    uint8_t data[RX_SIZE + 2];
} carry_t;
extern uint32_t _ebss;
#define CARRY ((carry_t *)(((uintptr_t)&_ebss + 7) & ~(uintptr_t)7))

static void carry_input(void) {
    carry_t *k = CARRY;
    uint32_t n = 0;
    if (MP_STATE_THREAD(mp_pending_exception) == MP_OBJ_FROM_PTR(&MP_STATE_VM(mp_kbd_exception))) {
        k->data[n++] = 3;
        for (uint32_t i = kbd_at - rx_tail <= rx_head - rx_tail ? kbd_at : rx_tail; i != rx_head; i++) {
            k->data[n++] = rx_buf[i % RX_SIZE];
        }
    }
    if (UART0->STATE & STATE_RXFULL) {
        k->data[n++] = UART0->DATA & 0xff;
    }
    k->n = n;
    k->magic = CARRY_MAGIC;
}

static void take_carried(void) {
    carry_t *k = CARRY;
    if (k->magic == CARRY_MAGIC) {
        k->magic = 0;
        for (uint32_t i = 0; i < k->n && i < RX_SIZE + 2; i++) {
            rx_take(k->data[i]);
        }
    }
}

static void uart0_rx_irq(void) {
    UART0->INTSTATUS = INT_RX;
    rx_drain();
}

static void rx_poll(void);

// the port's 16 exception vectors plus the MPS2's 32 interrupts, in RAM (VTOR points here)
static uint32_t vectors[48] __attribute__((aligned(256)));

void __real_uart_init(void);
void __wrap_uart_init(void) {
    __real_uart_init();
    extern const uint32_t isr_vector[];
    for (int i = 0; i < 16; i++) {
        vectors[i] = isr_vector[i];
    }
    for (int i = 16; i < 48; i++) {
        vectors[i] = vectors[3];            // the port's HardFault handler
    }
    vectors[16 + UART0_RX_IRQ] = (uint32_t)uart0_rx_irq;
    vectors[16 + TIMER0_IRQ] = (uint32_t)timer0_irq;
    port_systick = (void (*)(void))isr_vector[15];
    vectors[15] = (uint32_t)systick;
    FPGAIO_PRESCALE = 24;                   // COUNTER in µs
    SCB_VTOR = (uint32_t)vectors;
    take_carried();     // input sent while the board reset, before any that came since
    UART0->CTRL |= CTRL_RX_INTEN;
    NVIC_ISER = (1u << UART0_RX_IRQ) | (1u << TIMER0_IRQ);
    rx_poll();          // a byte that came before the interrupt was on raises none: take it
}

// the buffer is empty: take what waits in the UART (a byte whose interrupt was missed would
// otherwise block the line for good: QEMU holds the next one back until it is read)
static void rx_poll(void) {
    if (UART0->STATE & STATE_RXFULL) {
        __asm__ volatile ("cpsid i");
        rx_drain();
        __asm__ volatile ("cpsie i");
    }
}

int __wrap_uart_rx_any(void) {
    if (rx_head == rx_tail) {
        rx_poll();
    }
    return rx_head != rx_tail;
}

int __wrap_uart_rx_chr(void) {
    if (rx_head == rx_tail) {
        rx_poll();
    }
    if (rx_head == rx_tail) {
        // nothing yet: a pending Ctrl-C is raised here (a read waiting for input can be
        // interrupted), else sleep until the next interrupt (a byte, or SysTick within 1 ms)
        mp_handle_pending(MP_HANDLE_PENDING_CALLBACKS_AND_EXCEPTIONS);
        __asm__ volatile ("wfi");
        return -1;
    }
    int c = rx_buf[rx_tail % RX_SIZE];
    rx_tail++;
    __asm__ volatile ("cpsid i");
    rx_drain();                             // what waited in the UART while the buffer was full
    __asm__ volatile ("cpsie i");
    return c;
}

// ---------------------------------------------------------------------------- flash
#define FLASH_BLOCK (4096)
#define FLASH_BLOCKS (256)
#define FLASH_SIZE (FLASH_BLOCK * FLASH_BLOCKS)
static uint8_t flash_mem[FLASH_SIZE];
static bool flash_ready;
static int flash_fd = -1;                   // the host file, -1: RAM only

// RAM, filled from "flash=PATH" when given (a short or new file is completed with erased
// blocks); stays as it is across soft resets, reloaded after a hard one
static void flash_init(void) {
    if (flash_ready) {
        return;
    }
    flash_ready = true;
    memset(flash_mem, 0xff, FLASH_SIZE);
    char path[256];
    if (!setting("flash", path, sizeof(path))) {
        return;
    }
    int fd = host_open(path, MODE_RB_PLUS);
    if (fd < 0) {
        fd = host_open(path, MODE_WB_PLUS);
    }
    if (fd < 0) {
        mp_printf(&mp_plat_print, "rwqemu: cannot open the flash file %s; RAM only\n", path);
        return;
    }
    int len = host_flen(fd);
    if (len < 0) {
        len = 0;
    }
    if (len > FLASH_SIZE) {
        len = FLASH_SIZE;
    }
    host_seek(fd, 0);
    if ((int)host_rw(SYS_READ, fd, flash_mem, len) != len) {
        mp_printf(&mp_plat_print, "rwqemu: short read of %s\n", path);
    }
    if (len < FLASH_SIZE) {
        host_seek(fd, len);
        host_rw(SYS_WRITE, fd, flash_mem + len, FLASH_SIZE - len);
    }
    flash_fd = fd;
}

static void flash_write_through(uint32_t addr, uint32_t len) {
    if (flash_fd >= 0) {
        host_seek(flash_fd, addr);
        if (host_rw(SYS_WRITE, flash_fd, flash_mem + addr, len) != len) {
            mp_raise_OSError(MP_EIO);
        }
    }
}

typedef struct {
    mp_obj_base_t base;
} flash_obj_t;

static const mp_obj_type_t flash_type;
static const flash_obj_t flash_obj = {{&flash_type}};

static mp_obj_t flash_make_new(const mp_obj_type_t *type, size_t n_args, size_t n_kw, const mp_obj_t *args) {
    mp_arg_check_num(n_args, n_kw, 0, 0, false);
    flash_init();
    return MP_OBJ_FROM_PTR(&flash_obj);
}

// the byte range of (block, offset, length), OSError when outside the flash
static uint32_t flash_addr(mp_obj_t block, size_t n_args, const mp_obj_t *args, size_t len) {
    mp_int_t b = mp_obj_get_int(block);
    mp_int_t off = n_args > 3 ? mp_obj_get_int(args[3]) : 0;
    if (b < 0 || off < 0 || (uint64_t)b * FLASH_BLOCK + off + len > FLASH_SIZE) {
        mp_raise_OSError(MP_EINVAL);
    }
    return b * FLASH_BLOCK + off;
}

static mp_obj_t flash_readblocks(size_t n_args, const mp_obj_t *args) {
    mp_buffer_info_t buf;
    mp_get_buffer_raise(args[2], &buf, MP_BUFFER_WRITE);
    uint32_t a = flash_addr(args[1], n_args, args, buf.len);
    memcpy(buf.buf, flash_mem + a, buf.len);
    return mp_const_none;
}
static MP_DEFINE_CONST_FUN_OBJ_VAR_BETWEEN(flash_readblocks_obj, 3, 4, flash_readblocks);

// writeblocks(block, buf): erase and write whole blocks; with an offset: program only
static mp_obj_t flash_writeblocks(size_t n_args, const mp_obj_t *args) {
    mp_buffer_info_t buf;
    mp_get_buffer_raise(args[2], &buf, MP_BUFFER_READ);
    uint32_t a = flash_addr(args[1], n_args, args, buf.len);
    memcpy(flash_mem + a, buf.buf, buf.len);
    flash_write_through(a, buf.len);
    return mp_const_none;
}
static MP_DEFINE_CONST_FUN_OBJ_VAR_BETWEEN(flash_writeblocks_obj, 3, 4, flash_writeblocks);

static mp_obj_t flash_ioctl(mp_obj_t self, mp_obj_t op_in, mp_obj_t arg) {
    switch (mp_obj_get_int(op_in)) {
        case MP_BLOCKDEV_IOCTL_BLOCK_COUNT:
            return MP_OBJ_NEW_SMALL_INT(FLASH_BLOCKS);
        case MP_BLOCKDEV_IOCTL_BLOCK_SIZE:
            return MP_OBJ_NEW_SMALL_INT(FLASH_BLOCK);
        case MP_BLOCKDEV_IOCTL_BLOCK_ERASE: {
            mp_int_t b = mp_obj_get_int(arg);
            if (b < 0 || b >= FLASH_BLOCKS) {
                return MP_OBJ_NEW_SMALL_INT(-MP_EINVAL);
            }
            memset(flash_mem + b * FLASH_BLOCK, 0xff, FLASH_BLOCK);
            flash_write_through(b * FLASH_BLOCK, FLASH_BLOCK);
            return MP_OBJ_NEW_SMALL_INT(0);
        }
        default:                            // init, deinit, sync: nothing to do
            return MP_OBJ_NEW_SMALL_INT(0);
    }
}
static MP_DEFINE_CONST_FUN_OBJ_3(flash_ioctl_obj, flash_ioctl);

static const mp_rom_map_elem_t flash_locals_table[] = {
    { MP_ROM_QSTR(MP_QSTR_readblocks), MP_ROM_PTR(&flash_readblocks_obj) },
    { MP_ROM_QSTR(MP_QSTR_writeblocks), MP_ROM_PTR(&flash_writeblocks_obj) },
    { MP_ROM_QSTR(MP_QSTR_ioctl), MP_ROM_PTR(&flash_ioctl_obj) },
};
static MP_DEFINE_CONST_DICT(flash_locals, flash_locals_table);

static MP_DEFINE_CONST_OBJ_TYPE(flash_type, MP_QSTR_Flash, MP_TYPE_FLAG_NONE,
    make_new, flash_make_new, locals_dict, &flash_locals);

// ---------------------------------------------------------------------------- module
static mp_obj_t rw_reset(void) {
    __asm__ volatile ("cpsid i");
    UART0->CTRL &= ~CTRL_RX_EN;             // QEMU holds the host's next bytes from here
    carry_input();
    SCB_AIRCR = (0x5fau << 16) | (1u << 2);  // SYSRESETREQ
    for (;;) {
        __asm__ volatile ("wfi");
    }
    return mp_const_none;
}
static MP_DEFINE_CONST_FUN_OBJ_0(rw_reset_obj, rw_reset);

// getenv(key, default=None): a setting of the -append line
static mp_obj_t rw_getenv(size_t n_args, const mp_obj_t *args) {
    char v[256];
    if (setting(mp_obj_str_get_str(args[0]), v, sizeof(v))) {
        return mp_obj_new_str(v, strlen(v));
    }
    return n_args > 1 ? args[1] : mp_const_none;
}
static MP_DEFINE_CONST_FUN_OBJ_VAR_BETWEEN(rw_getenv_obj, 1, 2, rw_getenv);

// host_append(path, data): append bytes or str to a file on the host (the plant's trace)
static mp_obj_t rw_host_append(mp_obj_t path, mp_obj_t data) {
    mp_buffer_info_t buf;
    mp_get_buffer_raise(data, &buf, MP_BUFFER_READ);
    // QEMU 7.2 opens "ab" without O_APPEND (each write lands at 0): write at the length
    const char *p = mp_obj_str_get_str(path);
    int fd = host_open(p, MODE_RB_PLUS);
    if (fd < 0) {
        fd = host_open(p, MODE_WB_PLUS);
    }
    if (fd < 0) {
        mp_raise_OSError(MP_ENOENT);
    }
    int len = host_flen(fd);
    host_seek(fd, len > 0 ? len : 0);
    uint32_t n = host_rw(SYS_WRITE, fd, buf.buf, buf.len);
    host_close(fd);
    if (n != buf.len) {
        mp_raise_OSError(MP_EIO);
    }
    return mp_const_none;
}
static MP_DEFINE_CONST_FUN_OBJ_2(rw_host_append_obj, rw_host_append);

// host_read(path): the bytes of a file on the host (how the PC side fills a flash quickly)
static mp_obj_t rw_host_read(mp_obj_t path) {
    int fd = host_open(mp_obj_str_get_str(path), 1);    // "rb"
    if (fd < 0) {
        mp_raise_OSError(MP_ENOENT);
    }
    int len = host_flen(fd);
    if (len < 0) {
        host_close(fd);
        mp_raise_OSError(MP_EIO);
    }
    vstr_t v;
    vstr_init_len(&v, len);
    uint32_t n = host_rw(SYS_READ, fd, v.buf, len);
    host_close(fd);
    if (n != (uint32_t)len) {
        vstr_clear(&v);
        mp_raise_OSError(MP_EIO);
    }
    return mp_obj_new_bytes_from_vstr(&v);
}
static MP_DEFINE_CONST_FUN_OBJ_1(rw_host_read_obj, rw_host_read);

static const mp_rom_map_elem_t rwqemu_globals_table[] = {
    { MP_ROM_QSTR(MP_QSTR_host_read), MP_ROM_PTR(&rw_host_read_obj) },
    { MP_ROM_QSTR(MP_QSTR___name__), MP_ROM_QSTR(MP_QSTR_rwqemu) },
    { MP_ROM_QSTR(MP_QSTR_Flash), MP_ROM_PTR(&flash_type) },
    { MP_ROM_QSTR(MP_QSTR_reset), MP_ROM_PTR(&rw_reset_obj) },
    { MP_ROM_QSTR(MP_QSTR_getenv), MP_ROM_PTR(&rw_getenv_obj) },
    { MP_ROM_QSTR(MP_QSTR_host_append), MP_ROM_PTR(&rw_host_append_obj) },
};
static MP_DEFINE_CONST_DICT(rwqemu_globals, rwqemu_globals_table);

const mp_obj_module_t rwqemu_module = {
    .base = { &mp_type_module },
    .globals = (mp_obj_dict_t *)&rwqemu_globals,
};
MP_REGISTER_MODULE(MP_QSTR_rwqemu, rwqemu_module);

// ---------------------------------------------------------------------------- boot
// after every mp_init (power-up and soft reset): the filesystem, boot.py; main.py waits for
// the friendly REPL (not after a soft reset in the raw REPL, as on a board)
static bool run_main;

void __real_mp_init(void);
void __wrap_mp_init(void) {
    booting = true;
    __real_mp_init();
    pyexec_frozen_module("_boot.py", false);
    pyexec_file_if_exists("boot.py");
    run_main = pyexec_mode_kind == PYEXEC_MODE_FRIENDLY_REPL;
}

// a REPL starts: a Ctrl-C from the boot that found nothing to stop is forgotten
static void boot_done(void) {
    if (boot_interrupted && MP_STATE_MAIN_THREAD(mp_pending_exception) == MP_OBJ_FROM_PTR(&MP_STATE_VM(mp_kbd_exception))) {
        MP_STATE_MAIN_THREAD(mp_pending_exception) = MP_OBJ_NULL;
    }
    booting = false;
    boot_interrupted = false;
    starting_main = false;
}

int __real_pyexec_friendly_repl(void);
int __wrap_pyexec_friendly_repl(void) {
    if (run_main) {
        run_main = false;
        starting_main = true;
        if (!boot_interrupted && mp_import_stat("main.py") == MP_IMPORT_STAT_FILE) {
            // the simulated arm first (a no-op without the firmware's parameters)
            int ret = pyexec_frozen_module("_plant.py", true);
            if (ret & PYEXEC_FORCED_EXIT) {
                return ret;
            }
            if (ret == PYEXEC_NORMAL_EXIT && !boot_interrupted) {
                ret = pyexec_file("main.py");
                if (ret & PYEXEC_FORCED_EXIT) {
                    return ret;                 // SystemExit: a soft reset
                }
            }
        }
    }
    boot_done();
    return __real_pyexec_friendly_repl();
}

int __real_pyexec_raw_repl(void);
int __wrap_pyexec_raw_repl(void) {
    boot_done();
    return __real_pyexec_raw_repl();
}
