// runner.js - a RobotWorks Pico image on an emulated RP2040 (rp2040js), stepped by a supervisor.
//
//   node pico/runner.js --modules DIR --bootrom FILE --uf2 FILE [--flash-image FILE]
//
// DIR holds node_modules/rp2040js (build/pico/node: `npm ci` of pico/package-lock.json).
//
// The supervisor (host/pico_chip.py, CPython) owns time: it sends one command per line on
// stdin and reads the answers on stdout (logs go to stderr):
//   R <until> [<cycle>:<gpio>:<level> ...]   run the chip to absolute cycle <until> (125 MHz),
//                                            setting input pins at the given cycles on the way
//   U <hex>                                  bytes from the host into the USB CDC (now)
//   W <gpio> <0|1>                           report every edge on this output pin (or stop)
//   S <file>                                 write the flash's filesystem region to <file>
//   Q                                        quit
// Answers, then `D <cycle> <waiting-cycles>` closing each command:
//   O <hex>                                  bytes the USB CDC sent to the host
//   P <gpio> <json>                          a pin's output changed (see pinOutput)
//   E <cycle> <gpio> <level>                 an edge on a watched pin
//   X <cycle> <reason>                       the chip reset (watchdog/machine.reset)
//   L <text>                                 a line for the supervisor's log
//
// rp2040js gaps closed here (its node_modules stay as installed, version pinned):
// - PIO: stepped in lockstep with the CPU, each state machine at its own clock divider and
//   instruction delays, never on the library's own timer loop. A block whose state machines
//   nobody observes is caught up lazily (before a register access or an input edge), and a
//   machine that loops without any change is fast-forwarded whole loops: the same result as
//   stepping every cycle, at a fraction of the cost.
// - Pads reset as the silicon's (input enabled, pull-down), not with input disabled.
// - Flash: the boot ROM's flash_range_erase / flash_range_program (what MicroPython's
//   rp2_flash.c reaches through pico-sdk) are done on the emulated flash, taking the flash
//   chip's typical times; connect/exit-XIP/flush are no-ops. The flash survives resets.
// - Watchdog and machine.reset(): a new chip boots from the same flash (the library only logs).
import { createRequire } from 'node:module';
import fs from 'node:fs';
import path from 'node:path';

const args = {};
for (let i = 2; i < process.argv.length; i += 2) args[process.argv[i].replace(/^--/, '')] = process.argv[i + 1];
const require = createRequire(path.resolve(args.modules, 'package.json'));
const { RP2040, USBCDC, GPIOPinState } = require('rp2040js');

const HZ = 125000000;
const NS_PER_CYCLE = 1e9 / HZ;
const FLASH_SIZE = 2 * 1024 * 1024;                  // RPI_PICO
const FS_BYTES = 1408 * 1024;                        // MICROPY_HW_FLASH_STORAGE_BYTES
const FS_BASE = FLASH_SIZE - FS_BYTES;
const SECTOR = 4096;
const PAGE = 256;
// W25Q16JV typical times: 4 KB sector erase 45 ms, 256 B page program 0.4 ms
const ERASE_CYCLES_PER_SECTOR = Math.round(0.045 * HZ);
const PROGRAM_CYCLES_PER_PAGE = Math.round(0.0004 * HZ);
const PAD_RESET = 0x56;                              // IE, 4 mA, pull-down, Schmitt
const FUNC_PWM = 4;
const FUNC_SIO = 5;
const FUNC_PIO0 = 6;                                 // PIO1 is 7

const log = (msg) => process.stderr.write(`runner: ${msg}\n`);
console.log = console.info = console.debug = (...a) => process.stderr.write(a.join(' ') + '\n');

const bootrom = new Uint32Array(new Uint8Array(fs.readFileSync(args.bootrom)).buffer);
const flash = new Uint8Array(16 * 1024 * 1024).fill(0xff);   // outlives each chip instance
loadUF2(fs.readFileSync(args.uf2), flash);
if (args['flash-image'] && fs.existsSync(args['flash-image'])) {
  const img = fs.readFileSync(args['flash-image']);
  flash.set(img.subarray(0, FS_BYTES), FS_BASE);
}

function loadUF2(data, into) {
  for (let off = 0; off + 512 <= data.length; off += 512) {
    const v = new DataView(data.buffer, data.byteOffset + off, 512);
    if (v.getUint32(0, true) !== 0x0a324655 || v.getUint32(4, true) !== 0x9e5d5157) throw new Error('not a UF2 file');
    const addr = v.getUint32(12, true);
    const n = v.getUint32(16, true);
    if (addr >= 0x10000000 && addr + n <= 0x10000000 + into.length) {
      into.set(data.subarray(off + 32, off + 32 + n), addr - 0x10000000);
    }
  }
}

// ------------------------------------------------------------------ output to the supervisor
let out = [];
const send = (line) => out.push(line);
function flushOut() {
  if (out.length) {
    fs.writeSync(1, out.join('\n') + '\n');
    out = [];
  }
}

// ------------------------------------------------------------------ time
let T = 0;                 // absolute cycles since the runner started (the supervisor's clock)
let chipBase = 0;          // T at the start of the present chip instance (its clock counts from 0)
let stallUntil = 0;        // the CPU is busy in a ROM flash operation until this T
let waited = 0;            // cycles spent in WFI/WFE (or stalled) during the present command
let pendingReset = null;

// ------------------------------------------------------------------ the chip
let mcu, cdc, pioBlocks, romHooks;
const hostQueue = [];      // bytes for the USB CDC, fed as its FIFO has room
const watched = new Map(); // gpio -> last level (edge reporting)
let lastPins = new Array(30).fill('');

function newChip() {
  mcu = new RP2040();
  mcu.logger = {
    debug() {}, info() {},
    warn: rateLimited('warn'), error: rateLimited('error'),
  };
  mcu.loadBootrom(bootrom);          // (its reset() erases its own flash array: ours replaces it)
  mcu.flash = flash;                 // one array for every instance: writes land in `flash`
  mcu.flash16 = new Uint16Array(flash.buffer);
  mcu.flashView = new DataView(flash.buffer);
  // The boot ROM's own flash boot reads boot2 through the SSI's data register, which the
  // library does not emulate (it would fall back to USB boot): start at boot2 in flash, as
  // the ROM does after its checksum passes. Everything else of the ROM (float routines,
  // function tables) is the real one.
  mcu.core.reset();
  mcu.core.PC = 0x10000000;
  for (const pin of mcu.gpio) pin.padValue = PAD_RESET;
  patchVreg(chipBase === 0);
  patchPIO();
  refreshEager();
  patchFlashROM();
  const wd = mcu.peripherals[0x40058];
  wd.onWatchdogTrigger = () => {
    // the chip resets here; stop the timer, whose alarm would otherwise fire again at once
    // (the library reschedules it at the same instant, forever)
    wd.alarm.enable = false;
    wd.timer.enable = false;
    pendingReset = 'watchdog';
  };
  mcu.pwm.gpioSet = wrapGpioSet(mcu.pwm.gpioSet.bind(mcu.pwm));
  for (const [g, level] of extLevels) mcu.gpio[g].setInputValue(level);
  cdc = new USBCDC(mcu.usbCtrl);
  cdc.onSerialData = (buf) => send('O ' + Buffer.from(buf).toString('hex'));
  cdc.onDeviceConnected = () => send('L usb cdc connected');
  lastPins = new Array(30).fill('');
}

const warned = new Map();
function rateLimited(kind) {
  return (name, msg) => {
    const key = name + msg.slice(0, 40);
    const n = (warned.get(key) || 0) + 1;
    warned.set(key, n);
    if (n <= 3) log(`${kind} [${name}] ${msg}`);
    if (kind === 'error') throw new Error(`[${name}] ${msg}`);
  };
}

function wrapGpioSet(orig) {
  return (index, value) => {
    orig(index, value);
    if (watched.has(index)) reportEdge(index);
  };
}

function reportEdge(gpio, at = T) {
  const pin = mcu.gpio[gpio];
  const level = pin.outputEnable ? (pin.outputValue ? 1 : 0) : -1;
  if (watched.get(gpio) !== level) {
    watched.set(gpio, level);
    send(`E ${at} ${gpio} ${level}`);
  }
}

// Watched pins on this PIO block's function: their edges are reported at the PIO clock that
// made them (a bit mask of GPIOs; 0 when none, the usual case, which costs nothing).
function pioWatchMask(blk) {
  if (!watched.size) return 0;
  const func = FUNC_PIO0 + pioBlocks.indexOf(blk);
  let mask = 0;
  for (const g of watched.keys()) if (mcu.gpio[g].functionSelect === func) mask |= 1 << g;
  return mask;
}

function pioEdges(blk, mask, at) {
  const p = blk.pio;
  const out = (p.pinValues & mask) | ((p.pinDirections & mask) * 2 ** 30);
  if (out === blk.lastOut) return;
  blk.lastOut = out;
  for (let g = 0; g < 30; g++) if (mask & (1 << g)) reportEdge(g, Math.ceil(at));
}

// VREG_AND_CHIP_RESET, which the library leaves unimplemented (reads 0xffffffff): the boot
// ROM would take CHIP_RESET's PSM_RESTART_FLAG for a debugger's restart and wait for it.
function patchVreg(powerOn) {
  const Unimpl = mcu.peripherals[0x40064].constructor;
  const p = new Unimpl(mcu, 'VREG_AND_CHIP_RESET');
  const regs = [0xb1, 0x91, powerOn ? 0x100 : 0];    // VREG, BOD, CHIP_RESET (HAD_POR)
  p.readUint32 = (offset) => (offset < 12 ? regs[offset >> 2] : 0);
  p.writeUint32 = (offset, value) => {
    if (offset === 0 || offset === 4) regs[offset >> 2] = value;
    else if (offset === 8) regs[2] &= ~(value & 0x01000000);
  };
  mcu.peripherals[0x40064] = p;
}

// ------------------------------------------------------------------ PIO in lockstep
// Each enabled state machine has `at`: the T of its next PIO clock. stepBlock(b, upTo) runs
// it to upTo. Blocks are stepped lazily: before anything can observe them.
function patchPIO() {
  pioBlocks = mcu.pio.map((pio) => ({ pio, upTo: 0, sms: [] }));
  for (const blk of pioBlocks) {
    const { pio } = blk;
    pio.run = () => {};                      // never the library's own timer loop
    const read = pio.readUint32.bind(pio);
    const write = pio.writeUint32.bind(pio);
    pio.readUint32 = (offset) => { catchUp(blk); forgetLoops(blk); return read(offset); };
    pio.writeUint32 = (offset, value) => {
      catchUp(blk);
      forgetLoops(blk);
      write(offset, value);
      if (offset === 0x000 || (offset >= 0x0c8 && offset <= 0x124)) refreshMachines(blk, offset, value);
      refreshEager();
    };
    for (const sm of pio.machines) {
      sm.at = 0;
      sm.div = 1;
    }
  }
  // pads and IO control change what the PIO reads: catch up first
  for (const base of [0x40014, 0x4001c]) {
    const p = mcu.peripherals[base];
    const write = p.writeUint32.bind(p);
    p.writeUint32 = (offset, value) => {
      catchUpAll();
      for (const blk of pioBlocks) forgetLoops(blk);
      write(offset, value);
    };
  }
}

function clockDiv(sm) {
  const i = sm.clockDivInt === 0 ? 65536 : sm.clockDivInt;
  return i + sm.clockDivFrac / 256;
}

function refreshMachines(blk, offset, value) {
  for (const sm of blk.pio.machines) {
    const d = clockDiv(sm);
    if (d !== sm.div) sm.div = d;
  }
  if (offset === 0x000) {
    for (let i = 0; i < 4; i++) {
      const sm = blk.pio.machines[i];
      const wasOn = blk.sms.includes(sm);
      if (sm.enabled && !wasOn) { sm.at = T; sm.snap = null; }
      if (value & (1 << (8 + i))) sm.at = T;         // CLKDIV_RESTART
    }
    blk.sms = blk.pio.machines.filter((sm) => sm.enabled);
  }
  for (const sm of blk.sms) sm.snap = null;
}

// One PIO clock of sm: the number of clocks it took (1 + delay, or 1 while stalled).
function smClock(sm) {
  if (sm.waiting) {
    const c0 = sm.cycles;
    sm.checkWait();
    if (sm.waiting) return 1;
    return 1 + Math.max(0, sm.cycles - c0);
  }
  const c0 = sm.cycles;
  sm.updatePC = true;
  sm.executeInstruction(sm.pio.instructions[sm.pc]);
  if (sm.updatePC) sm.nextPC();
  if (sm.waiting) return 1;
  return Math.max(1, sm.cycles - c0);
}

function smState(sm) {
  const rx = sm.rxFIFO, tx = sm.txFIFO;
  let s = `${sm.pc},${sm.x},${sm.y},${sm.inputShiftReg},${sm.inputShiftCount},${sm.outputShiftReg},` +
    `${sm.outputShiftCount},${sm.waiting},${sm.pio.irq},${rx.itemCount},${tx.itemCount},` +
    `${sm.pio.pinValues},${sm.pio.pinDirections}`;     // (a loop may toggle a pin: not the same)
  for (let i = 0; i < rx.itemCount; i++) s += ',' + rx.buffer[(rx.start + i) % rx.buffer.length];
  for (let i = 0; i < tx.itemCount; i++) s += ',' + tx.buffer[(tx.start + i) % tx.buffer.length];
  return s;
}

function stepBlock(blk, upTo) {
  const { sms } = blk;
  const mask = pioWatchMask(blk);
  if (sms.length === 1) {
    const sm = sms[0];
    // a lone machine whose whole state repeats at its wrap target loops unchanged until an
    // input or the CPU changes something: skip whole loops (not while its pins' edges are
    // watched: a loop may toggle them)
    while (sm.at <= upTo) {
      if (!mask && sm.pc === sm.wrapBottom && !sm.waiting && !sm.execValid) {
        const st = smState(sm);
        if (sm.snap && sm.snap.st === st && sm.at > sm.snap.at) {
          const period = sm.at - sm.snap.at;
          const n = Math.floor((upTo - sm.at) / period);
          if (n > 0) sm.at += n * period;
          sm.snap = { st, at: sm.at };
          if (sm.at > upTo) break;
        } else {
          sm.snap = { st, at: sm.at };
        }
      }
      const at = sm.at;
      sm.at += smClock(sm) * sm.div;
      if (mask) pioEdges(blk, mask, at);
    }
  } else {
    for (;;) {
      let next = null;
      for (const sm of sms) if (sm.at <= upTo && (next === null || sm.at < next.at)) next = sm;
      if (next === null) break;
      const at = next.at;
      next.at += smClock(next) * next.div;
      if (mask) pioEdges(blk, mask, at);
    }
  }
  blk.pio.checkChangedPins();
  blk.upTo = upTo;
  if (blk.pio.pinDirections && !eagerBlocks.includes(blk)) refreshEager();
}

function catchUp(blk) {
  if (blk.sms.length && blk.upTo < T) stepBlock(blk, T);
  else blk.upTo = T;
}

function catchUpAll() {
  for (const blk of pioBlocks) catchUp(blk);
}

// After anything outside a machine changed (a pin, a register), a loop seen before proves
// nothing about the next one.
function forgetLoops(blk) {
  for (const sm of blk.sms) sm.snap = null;
}

// A block must be stepped eagerly when something outside the CPU watches it: its interrupts
// or output pins. Otherwise stepping waits until the CPU or a pin change needs it.
function eager(blk) {
  const p = blk.pio;
  return blk.sms.length && (p.irq0IntEnable || p.irq1IntEnable || p.pinDirections);
}

// ------------------------------------------------------------------ flash through the boot ROM
function romFunc(code) {
  const table = mcu.readUint16(0x14);
  for (let a = table; ; a += 4) {
    const c = mcu.readUint16(a);
    if (!c) return -1;
    if (c === code) return mcu.readUint16(a + 2) & ~1;
  }
}
const romCode = (s) => s.charCodeAt(0) | (s.charCodeAt(1) << 8);

function patchFlashROM() {
  romHooks = new Map();
  const done = () => 0;
  romHooks.set(romFunc(romCode('IF')), done);     // connect_internal_flash
  romHooks.set(romFunc(romCode('EX')), done);     // flash_exit_xip
  romHooks.set(romFunc(romCode('FC')), done);     // flash_flush_cache
  romHooks.set(romFunc(romCode('RE')), () => {    // flash_range_erase(addr, count, block, cmd)
    const r = mcu.core.registers;
    const addr = r[0] >>> 0, count = r[1] >>> 0;
    const a0 = Math.floor(addr / SECTOR) * SECTOR;
    const a1 = Math.ceil((addr + count) / SECTOR) * SECTOR;
    if (a1 <= FLASH_SIZE) flash.fill(0xff, a0, a1);
    return ((a1 - a0) / SECTOR) * ERASE_CYCLES_PER_SECTOR;
  });
  romHooks.set(romFunc(romCode('RP')), () => {    // flash_range_program(addr, data, count)
    const r = mcu.core.registers;
    const addr = r[0] >>> 0, data = r[1] >>> 0, count = r[2] >>> 0;
    if (addr + count <= FLASH_SIZE) {
      for (let i = 0; i < count; i++) flash[addr + i] &= mcu.readUint8(data + i);   // NOR: 1 -> 0 only
    }
    return Math.ceil(count / PAGE) * PROGRAM_CYCLES_PER_PAGE;
  });
  romHooks.delete(-1);
}

// ------------------------------------------------------------------ pins for the plant
// What the chip drives on a pin, as the plant reads it: PWM (from the slice's registers),
// a level (SIO output), or nothing (input / other function).
function pinOutput(gpio) {
  const pin = mcu.gpio[gpio];
  const f = pin.functionSelect;
  if (f === FUNC_PWM) {
    const ch = mcu.pwm.channels[(gpio >> 1) & 7];
    const b = gpio & 1;
    if (!(ch.csr & 1)) return '{"pwm":null}';
    const ph = ch.csr & 2 ? 2 : 1;
    const intDiv = (ch.div >> 4) & 0xff;
    const div = (intDiv ? intDiv : 256) + (ch.div & 0xf) / 16;
    const top = ch.top;
    let cc = b ? ch.cc >>> 16 : ch.cc & 0xffff;
    const inv = ch.csr & (b ? 8 : 4);
    const periodCycles = (top + 1) * ph * div;
    const highCycles = Math.min(cc, top + 1) * ph * div;
    const hi = inv ? periodCycles - highCycles : highCycles;
    // [period, high time, one count of the slice's counter], ns
    return `{"pwm":[${periodCycles * NS_PER_CYCLE},${hi * NS_PER_CYCLE},${ph * div * NS_PER_CYCLE}]}`;
  }
  if (f === FUNC_SIO && pin.outputEnable) return `{"level":${pin.outputValue ? 1 : 0}}`;
  return '{}';
}

function reportPins() {
  for (let g = 0; g < 30; g++) {
    const s = pinOutput(g);
    if (s !== lastPins[g]) {
      lastPins[g] = s;
      send(`P ${g} ${s}`);
    }
  }
}

// ------------------------------------------------------------------ running
function feedHost() {
  while (hostQueue.length && cdc.txFIFO.itemCount < cdc.txFIFO.size) cdc.sendSerialByte(hostQueue.shift());
}

const extLevels = new Map();   // gpio -> level the outside drives: it outlives a chip reset
function setInput(gpio, level) {
  extLevels.set(gpio, !!level);
  catchUpAll();
  for (const blk of pioBlocks) forgetLoops(blk);
  mcu.gpio[gpio].setInputValue(!!level);
}

let eagerBlocks = [];       // PIO blocks that must be stepped with every instruction
function refreshEager() {
  eagerBlocks = pioBlocks.filter(eager);
}

function advance(cycles) {
  T += cycles;
  // SimulationClock.tick, without its call when no alarm falls due (the hot path)
  const clk = mcu.clock;
  const to = clk.nanosCounter + cycles * NS_PER_CYCLE;
  const next = clk.nextAlarm;
  if (next && next.nanos <= to) clk.tick(cycles * NS_PER_CYCLE);
  else clk.nanosCounter = to;
  for (let i = 0; i < eagerBlocks.length; i++) stepBlock(eagerBlocks[i], T);
}

function idleTo(limit) {
  // WFI/WFE or a ROM flash stall: jump to the next clock alarm (or the limit)
  let to = limit;
  if (T < stallUntil) to = Math.min(to, stallUntil);
  else {
    const next = mcu.clock.nextAlarm;
    if (next) to = Math.min(to, chipBase + Math.ceil(next.nanos / NS_PER_CYCLE));
  }
  if (to <= T) to = T + 1;
  waited += to - T;
  advance(to - T);
}

function runTo(limit) {
  const core = mcu.core;
  const regs = core.registers;
  while (T < limit) {
    if (pendingReset) return;
    if (T < stallUntil || core.waiting) { idleTo(limit); continue; }
    const pc = regs[15];
    if (pc < 0x4000 && romHooks.has(pc)) {
      const cost = romHooks.get(pc)();
      core.PC = core.LR & ~1;
      advance(4);
      if (cost) stallUntil = T + cost;
      continue;
    }
    advance(core.executeInstruction());
    if (hostQueue.length) feedHost();
  }
}

function reset(reason) {
  catchUpAll();
  send(`X ${T} ${reason}`);
  chipBase = T;
  stallUntil = 0;
  pendingReset = null;
  hostQueue.length = 0;
  newChip();
}

function run(until, edges) {
  let i = 0;
  while (T < until) {
    while (i < edges.length && edges[i][0] <= T) { setInput(edges[i][1], edges[i][2]); i++; }
    const limit = i < edges.length ? Math.min(until, edges[i][0]) : until;
    runTo(limit);
    if (pendingReset) reset(pendingReset);
  }
  while (i < edges.length) { setInput(edges[i][1], edges[i][2]); i++; }
  catchUpAll();
  reportPins();
}

// ------------------------------------------------------------------ the command loop
newChip();
const inBuf = Buffer.alloc(1 << 16);
let pending = '';
function readLine() {
  for (;;) {
    const nl = pending.indexOf('\n');
    if (nl >= 0) {
      const line = pending.slice(0, nl);
      pending = pending.slice(nl + 1);
      return line;
    }
    let n;
    try {
      n = fs.readSync(0, inBuf, 0, inBuf.length, null);
    } catch (e) {
      if (e.code === 'EAGAIN') continue;
      if (e.code === 'EOF') return null;
      throw e;
    }
    if (n === 0) return null;
    pending += inBuf.toString('latin1', 0, n);
  }
}

for (;;) {
  const line = readLine();
  if (line === null || line === 'Q') break;
  const parts = line.split(' ');
  waited = 0;
  switch (parts[0]) {
    case 'R': {
      const edges = parts.slice(2).filter((e) => e).map((e) => e.split(':').map(Number));
      run(Number(parts[1]), edges);
      break;
    }
    case 'U':
      for (const b of Buffer.from(parts[1] || '', 'hex')) hostQueue.push(b);
      feedHost();
      break;
    case 'W': {
      const g = Number(parts[1]);
      if (parts[2] === '1') { watched.set(g, null); reportEdge(g); } else watched.delete(g);
      break;
    }
    case 'S':
      fs.writeFileSync(parts.slice(1).join(' '), flash.subarray(FS_BASE, FS_BASE + FS_BYTES));
      break;
    case 'I':
      send(`L pc=${mcu.core.PC.toString(16)} waiting=${mcu.core.waiting} stall=${stallUntil} T=${T} ns=${mcu.clock.nanos}`);
      break;
    default:
      send(`L unknown command ${parts[0]}`);
  }
  send(`D ${T} ${waited}`);
  flushOut();
}
