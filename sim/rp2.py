# rp2.py (sim) - rp2.asm_pio, rp2.PIO and rp2.StateMachine: an assembler and a PIO emulator.
#
# asm_pio runs the decorated function with the PIO instruction names in its globals, as
# MicroPython's rp2 module does, and yields a program list. StateMachine loads it into one
# of the two 32-instruction memories the way the Pico SDK does (the highest offset it fits),
# so a program that computes jump addresses (mov(pc, ...)) really runs only at offset 0 -
# and runs the program cycle by cycle on machine.HW's clock, reading the simulated pins.
# A loop that comes round to its wrap target with nothing changed is fast-forwarded to the
# next pin event, so an encoder program costs a few dozen emulated cycles per edge.
# Covered: jmp (all conditions), wait gpio/pin, in_, out, push, pull, mov (invert, reverse,
# pc, exec), set x/y, nop, delays, wrap; autopush/autopull; 4-deep FIFOs. Not covered:
# side-set, irq, pins outputs (a program using them raises NotImplementedError).
# Cycles are counted in integers: a float count stops at 2^24 in single precision (0.13 s
# at 125 MHz) and the emulator would spin there for ever.
import machine

_M32 = 0xFFFFFFFF
SYS_CLOCK = 125000000
DEPTH = 4


class PIO:
    IN_LOW = 0
    IN_HIGH = 1
    OUT_LOW = 2
    OUT_HIGH = 3
    SHIFT_LEFT = 0
    SHIFT_RIGHT = 1
    JOIN_NONE = 0
    JOIN_TX = 1
    JOIN_RX = 2
    IRQ_SM0 = 0x100

    def __init__(self, id):
        if id not in (0, 1):
            raise ValueError("PIO %r: the RP2040 has PIO 0 and 1" % id)
        self.id = id

    def remove_program(self, program=None):
        _mem(self.id).clear()


# ------------------------------------------------------------------------ assembler
class _Tok:
    def __init__(self, name, arg=None):
        self.name = name
        self.arg = arg

    def __repr__(self):
        return self.name


def _tok(name):
    return _Tok(name)


class _Ins:
    def __init__(self, op, a=None, b=None, c=None):
        self.op = op
        self.a = a
        self.b = b
        self.c = c
        self.delay = 0

    def __getitem__(self, n):
        if not 0 <= n <= 31:
            raise ValueError("delay %r is outside 0..31" % n)
        self.delay = n
        return self

    def side(self, v):
        raise NotImplementedError("side-set is not emulated")


class _Emit:
    def __init__(self, kw):
        self.kw = kw
        self.prog = []
        self.labels = {}
        self.wrap_target = None
        self.wrap = None

    def add(self, ins):
        self.prog.append(ins)
        if len(self.prog) > 32:
            raise ValueError("PIO program longer than 32 instructions")
        return ins


def _globals(em):
    g = {}
    for n in ("x", "y", "null", "isr", "osr", "pins", "pindirs", "pc", "exec", "pin", "status",
              "not_x", "x_dec", "not_y", "y_dec", "x_not_y", "not_osre",
              "block", "noblock", "iffull", "ifempty", "gpio", "irq_src"):
        g[n] = _Tok(n)

    def invert(t):
        return _Tok(t.name, "invert")

    def reverse(t):
        return _Tok(t.name, "reverse")

    def label(name):
        if name in em.labels:
            raise ValueError("label %r defined twice" % name)
        em.labels[name] = len(em.prog)

    def wrap_target():
        em.wrap_target = len(em.prog)

    def wrap():
        em.wrap = len(em.prog) - 1

    def nop():
        return em.add(_Ins("mov", "y", _Tok("y")))

    def jmp(cond, target=None):
        if target is None:
            cond, target = None, cond
        return em.add(_Ins("jmp", cond.name if cond is not None else None, target))

    def wait(pol, src, idx):
        return em.add(_Ins("wait", pol, src.name, idx))

    def in_(src, n):
        if not 1 <= n <= 32:
            raise ValueError("in_ bit count %r is outside 1..32" % n)
        return em.add(_Ins("in", src.name, n))

    def out(dst, n):
        if not 1 <= n <= 32:
            raise ValueError("out bit count %r is outside 1..32" % n)
        return em.add(_Ins("out", dst.name, n))

    def push(a=None, b=None):
        names = [t.name for t in (a, b) if t is not None]
        return em.add(_Ins("push", "iffull" in names, "noblock" not in names))

    def pull(a=None, b=None):
        names = [t.name for t in (a, b) if t is not None]
        return em.add(_Ins("pull", "ifempty" in names, "noblock" not in names))

    def mov(dst, src):
        return em.add(_Ins("mov", dst.name, src))

    def set(dst, v):
        if not 0 <= v <= 31:
            raise ValueError("set value %r is outside 0..31" % v)
        return em.add(_Ins("set", dst.name, v))

    def irq(*a):
        raise NotImplementedError("irq is not emulated")

    def word(v):
        raise NotImplementedError("word is not emulated")

    for f in (invert, reverse, label, wrap_target, wrap, nop, jmp, wait, in_, out, push, pull,
              mov, set, irq, word):
        g[f.__name__] = f
    g["in_"] = in_
    g["set"] = set
    return g


class _Program:
    def __init__(self, em):
        self.ins = em.prog
        self.labels = em.labels
        self.wrap_target = em.wrap_target or 0
        self.wrap = em.wrap if em.wrap is not None else len(em.prog) - 1
        self.kw = em.kw
        for i in self.ins:
            if i.op == "jmp" and not isinstance(i.b, int):
                if i.b not in self.labels:
                    raise ValueError("unknown label %r" % i.b)


def asm_pio(**kw):
    """Decorator: assemble a PIO program written with MicroPython's rp2 instruction names."""
    for k in kw:
        if k not in ("in_shiftdir", "out_shiftdir", "autopush", "autopull", "push_thresh",
                     "pull_thresh", "fifo_join", "set_init", "out_init", "sideset_init", "in_init"):
            raise TypeError("asm_pio: unexpected keyword %r" % k)

    def dec(f):
        em = _Emit(kw)
        g = f.__globals__
        old = {}
        mine = _globals(em)
        for n in mine:
            if n in g:
                old[n] = g[n]
            g[n] = mine[n]
        try:
            f()
        finally:
            for n in mine:
                if n in old:
                    g[n] = old[n]
                else:
                    del g[n]
        return _Program(em)
    return dec


def _one(src):
    em = _Emit({})
    eval(src, _globals(em))
    if len(em.prog) != 1:
        raise ValueError("exec() takes exactly one instruction, got %r" % src)
    return em.prog[0]


# ------------------------------------------------------------------------ emulator
def _mem(pio):
    """Instruction memory of PIO `pio` on the present chip: id(program) -> (offset, length).
    It lives on machine.HW, so machine.sim_reset() empties it like a real reset."""
    hw = machine.HW
    m = getattr(hw, "pio_mem", None)
    if m is None:
        m = ({}, {})
        hw.pio_mem = m
    return m[pio]


def _load(pio, prog):
    mem = _mem(pio)
    key = id(prog)
    if key in mem:
        return mem[key][0]
    n = len(prog.ins)
    used = [False] * 32
    for k in mem:
        o, ln = mem[k]
        for i in range(o, o + ln):
            used[i] = True
    for off in range(32 - n, -1, -1):
        if not any(used[off:off + n]):
            mem[key] = (off, n)
            return off
    raise OSError(12, "ENOMEM: no room for a %d-instruction program in PIO%d" % (n, pio))


def _rev(v):
    r = 0
    for _ in range(32):
        r = (r << 1) | (v & 1)
        v >>= 1
    return r


class StateMachine:
    def __init__(self, id, program=None, freq=-1, **kw):
        if not 0 <= id <= 7:
            raise ValueError("StateMachine %r: there are 8, numbered 0..7" % id)
        self.id = id
        self.pio = id >> 2
        self.active_ = False
        self.rx = []
        self.tx = []
        self.stalls = 0
        if program is not None:
            self.init(program, freq, **kw)

    def init(self, program, freq=-1, in_base=None, out_base=None, set_base=None, jmp_pin=None,
             sideset_base=None, in_shiftdir=None, out_shiftdir=None, push_thresh=None,
             pull_thresh=None):
        if freq == -1:
            freq = SYS_CLOCK
        if not SYS_CLOCK / 65536.0 <= freq <= SYS_CLOCK:
            raise ValueError("freq %r is outside %d..%d Hz" % (freq, SYS_CLOCK // 65536 + 1, SYS_CLOCK))
        kw = program.kw
        self.prog = program
        self.freq = int(freq)
        self.offset = _load(self.pio, program)
        self.code = [None] * 32
        for i in range(len(program.ins)):
            self.code[self.offset + i] = program.ins[i]
        self.in_base = in_base.id if in_base is not None else None
        self.jmp_pin = jmp_pin.id if jmp_pin is not None else None
        if out_base is not None or set_base is not None or sideset_base is not None:
            raise NotImplementedError("output pins are not emulated")
        self.in_right = (in_shiftdir if in_shiftdir is not None else kw.get("in_shiftdir", 0)) == PIO.SHIFT_RIGHT
        self.out_right = (out_shiftdir if out_shiftdir is not None else kw.get("out_shiftdir", 0)) == PIO.SHIFT_RIGHT
        self.push_thresh = push_thresh or kw.get("push_thresh", 32)
        self.pull_thresh = pull_thresh or kw.get("pull_thresh", 32)
        self.autopush = kw.get("autopush", False)
        self.autopull = kw.get("autopull", False)
        self.wrap_top = self.offset + program.wrap
        self.wrap_bottom = self.offset + program.wrap_target
        self.restart()
        if self not in machine.HW.machines:
            machine.HW.machines.append(self)

    def restart(self):
        self.pc = self.offset
        self.x = 0
        self.y = 0
        self.isr = 0
        self.osr = 0
        self.isr_n = 0
        self.osr_n = 32
        self.cyc = self._cycle_at(machine.HW.now_us)
        self.rx = []
        self.tx = []
        self._snap = None
        self._still = None

    def active(self, v=None):
        if v is None:
            return self.active_
        self.active_ = bool(v)
        self.cyc = max(self.cyc, self._cycle_at(machine.HW.now_us))
        self._snap = None
        self._still = None

    def _cycle_at(self, t_us):
        """The state machine's cycle count at time t_us (integers; split so the product
        stays a small int on a 64-bit port)."""
        s = t_us // 1000000            # (no divmod: its tuple would allocate per call)
        return s * self.freq + (t_us - s * 1000000) * self.freq // 1000000

    # ---- FIFOs
    def put(self, v, shift=0):
        if len(self.tx) >= DEPTH:
            raise RuntimeError("put() on a full TX FIFO would block forever in the simulation")
        self.tx.append((v << shift) & _M32)
        self._snap = None
        self._still = None

    def get(self, buf=None, shift=0):
        """One word from the RX FIFO, or with buf, as many words as buf holds, into buf (as
        the rp2 port's get(buf): each one waits for the SM to push it)."""
        if buf is None:
            return self._get(shift)
        for i in range(len(buf)):
            buf[i] = self._get(shift)
        return buf

    def _get(self, shift):
        if not self.rx:
            raise RuntimeError("get() on an empty RX FIFO would block forever")
        v = self.rx.pop(0) >> shift
        if self.active_:             # the SM refills within a few cycles of a freed slot
            st = self._still
            if st is not None and st[0] == machine.HW.version:
                if st[1] is not None:
                    self.rx.append(st[1])
            else:
                self._snap = None
                self._still = None
                self._cycles(self.cyc + 32)
        return v

    def rx_fifo(self):
        machine.HW.poll()
        return len(self.rx)

    def tx_fifo(self):
        return len(self.tx)

    def exec(self, src):
        ins = _one(src)
        self._snap = None
        self._still = None
        self._step(ins, True)

    # ---- running
    def _pins(self, n):
        v = 0
        base = self.in_base
        for i in range(n):
            g = (base + i) & 31
            v |= machine.HW.level(g) << i
        return v

    def _src(self, t, n=32):
        name = t.name if isinstance(t, _Tok) else t
        if name == "x":
            v = self.x
        elif name == "y":
            v = self.y
        elif name == "null":
            v = 0
        elif name == "isr":
            v = self.isr
        elif name == "osr":
            v = self.osr
        elif name == "pins":
            v = self._pins(n)
        elif name == "status":
            v = _M32 if len(self.tx) < 1 else 0
        else:
            raise NotImplementedError("source %r" % name)
        if isinstance(t, _Tok) and t.arg == "invert":
            v = ~v & _M32
        elif isinstance(t, _Tok) and t.arg == "reverse":
            v = _rev(v)
        return v

    def _push(self, block):
        if len(self.rx) >= DEPTH:
            if block:
                return False
        else:
            self.rx.append(self.isr)
        self.isr = 0
        self.isr_n = 0
        return True

    def _step(self, ins, forced=False):
        """Execute one instruction; return False if it stalled (pc unchanged)."""
        op = ins.op
        nxt = None
        if op == "jmp":
            c = ins.a
            take = True
            if c == "not_x":
                take = self.x == 0
            elif c == "x_dec":
                take = self.x != 0
                self.x = (self.x - 1) & _M32
            elif c == "not_y":
                take = self.y == 0
            elif c == "y_dec":
                take = self.y != 0
                self.y = (self.y - 1) & _M32
            elif c == "x_not_y":
                take = self.x != self.y
            elif c == "pin":
                take = machine.HW.level(self.jmp_pin) == 1
            elif c == "not_osre":
                take = self.osr_n < self.pull_thresh
            elif c is not None:
                raise NotImplementedError("jmp condition %r" % c)
            if take:
                t = ins.b
                nxt = self.offset + (t if isinstance(t, int) else self.prog.labels[t])
        elif op == "mov":
            d = ins.a
            v = self._src(ins.b)
            if d == "x":
                self.x = v
            elif d == "y":
                self.y = v
            elif d == "isr":
                self.isr = v
                self.isr_n = 0
            elif d == "osr":
                self.osr = v
                self.osr_n = 0
            elif d == "pc":
                nxt = v & 31
            elif d == "exec":
                raise NotImplementedError("mov(exec, ...)")
            else:
                raise NotImplementedError("mov destination %r" % d)
        elif op == "in":
            n = ins.b
            v = self._src(ins.a, n) & ((1 << n) - 1)
            if self.in_right:
                self.isr = ((self.isr >> n) | (v << (32 - n))) & _M32 if n < 32 else v
            else:
                self.isr = ((self.isr << n) | v) & _M32 if n < 32 else v
            self.isr_n = min(32, self.isr_n + n)
            if self.autopush and self.isr_n >= self.push_thresh:
                self._push(True)
        elif op == "out":
            n = ins.b
            mask = (1 << n) - 1 if n < 32 else _M32
            if self.out_right:
                v = self.osr & mask
                self.osr = self.osr >> n if n < 32 else 0
            else:
                v = (self.osr >> (32 - n)) & mask
                self.osr = (self.osr << n) & _M32 if n < 32 else 0
            self.osr_n = min(32, self.osr_n + n)
            d = ins.a
            if d == "x":
                self.x = v
            elif d == "y":
                self.y = v
            elif d == "null":
                pass
            elif d == "isr":
                self.isr = v
                self.isr_n = n
            elif d == "pc":
                nxt = v & 31
            else:
                raise NotImplementedError("out destination %r" % d)
        elif op == "push":
            if ins.a and self.isr_n < self.push_thresh:
                pass
            elif not self._push(ins.b):
                return False
        elif op == "pull":
            if ins.a and self.osr_n < self.pull_thresh:
                pass
            elif self.tx:
                self.osr = self.tx.pop(0)
                self.osr_n = 0
            elif ins.b:
                return False
            else:
                self.osr = self.x
                self.osr_n = 0
        elif op == "set":
            if ins.a == "x":
                self.x = ins.b
            elif ins.a == "y":
                self.y = ins.b
            else:
                raise NotImplementedError("set destination %r" % ins.a)
        elif op == "wait":
            pol, src, idx = ins.a, ins.b, ins.c
            if src == "gpio":
                lv = machine.HW.level(idx)
            elif src == "pin":
                lv = machine.HW.level((self.in_base + idx) & 31)
            else:
                raise NotImplementedError("wait source %r" % src)
            if lv != pol:
                return False
        if forced:
            if nxt is not None:
                self.pc = nxt
            return True
        if nxt is not None:
            self.pc = nxt
        elif self.pc == self.wrap_top:
            self.pc = self.wrap_bottom
        else:
            self.pc = (self.pc + 1) & 31
        return True

    def _state(self):
        return (self.x, self.y, self.isr, self.osr, self.isr_n, self.osr_n, len(self.tx),
                self._pins(2) if self.in_base is not None else 0,
                machine.HW.level(self.jmp_pin) if self.jmp_pin is not None else 0)

    def _cycles(self, target):
        code = self.code
        while self.cyc < target:
            if self.pc == self.wrap_bottom:
                st = self._state()
                if self._snap is not None and self._snap[0] == st:
                    loop = self.cyc - self._snap[1]
                    if loop > 0:
                        n = (target - self.cyc) // loop
                        if n > 0:
                            self.cyc += n * loop
                            if self._snap[2] is not None:     # the loop pushes every time round
                                while len(self.rx) < DEPTH:
                                    self.rx.append(self._snap[2])
                            # nothing changes now until a pin does: run_to() may skip outright
                            self._still = (machine.HW.version, self._snap[2])
                            if self.cyc >= target:
                                return
                self._snap = (st, self.cyc, None)
            ins = code[self.pc]
            if ins is None:
                raise RuntimeError("SM%d ran into PIO memory holding no program (pc %d)" % (self.id, self.pc))
            before = len(self.rx)
            isr = self.isr
            if self._step(ins):
                self.cyc += 1 + ins.delay
                if ins.op == "push" and self._snap is not None:
                    self._snap = (self._snap[0], self._snap[1], isr if len(self.rx) > before or before >= DEPTH else None)
            else:
                # stalled (wait, blocking push/pull): nothing changes until an outside event
                self.stalls += 1
                self.cyc = target
                return

    def run_to(self, t_us):
        if not self.active_:
            return
        target = self._cycle_at(t_us)
        st = self._still
        if st is not None:
            if st[0] == machine.HW.version:
                if target > self.cyc:
                    self.cyc = target
                return
            self._still = None
        self._cycles(target)
