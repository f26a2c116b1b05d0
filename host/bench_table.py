"""The summary of docs/performance.md: each benchmark on the three targets in one table.

Built from the blocks the bench tools write there (host/bench.py: the unix port, `<!-- bench -->`;
`--target qemu`: the qemu board, `<!-- bench-board -->`; host/bench_pico.py: the emulated
RP2040, `<!-- bench-pico -->`): the unix port's median µs, the qemu board's instructions and
the RP2040's cycles per call, and the ratios between them, then the firmware's load on both
boards. Each tool calls update() after writing its own block, so the summary always holds the
latest run of each; the stamps say when each was measured.
"""
from __future__ import annotations

import re
from pathlib import Path

BEGIN, END = "<!-- bench-summary:begin -->", "<!-- bench-summary:end -->"
BLOCKS = {"unix": ("<!-- bench:begin -->", "<!-- bench:end -->"),
          "qemu": ("<!-- bench-board:begin -->", "<!-- bench-board:end -->"),
          "pico": ("<!-- bench-pico:begin -->", "<!-- bench-pico:end -->")}


def block(doc: str, target: str) -> str:
    """The text between a target's markers ("" when the doc has none)."""
    begin, end = BLOCKS[target]
    m = re.search(re.escape(begin) + "(.*?)" + re.escape(end), doc, flags=re.S)
    return m.group(1) if m else ""


def tables(text: str) -> list[list[dict[str, str]]]:
    """The markdown tables in text, each a list of rows {header: cell}."""
    out: list[list[dict[str, str]]] = []
    head: list[str] | None = None
    for line in text.splitlines() + [""]:
        line = line.strip()
        if not line.startswith("|"):
            head = None
            continue
        cells = [c.strip() for c in line.strip("|").split("|")]
        if head is None:
            head = cells
            out.append([])
        elif not all(re.fullmatch(r":?-+:?", c) for c in cells):
            out[-1].append(dict(zip(head, cells)))
    return out


def number(cell: str) -> float | None:
    """A table's number: thousands separated by spaces or commas; None when empty."""
    s = cell.replace(",", "").replace(" ", "").replace("\u202f", "")
    m = re.match(r"-?[0-9.]+", s)
    return float(m.group(0)) if m else None


def stamp(text: str) -> str:
    """The block's first line ("Measured <date> ...")."""
    for line in text.strip().splitlines():
        return line.strip()
    return ""


def figures(doc: str) -> dict[str, dict[str, float]]:
    """{benchmark: {"unix_us", "qemu_instructions", "pico_cycles"}} from the three blocks."""
    out: dict[str, dict[str, float]] = {}

    def put(name: str, key: str, v: float | None) -> None:
        if v is not None:
            out.setdefault(name, {})[key] = v
    for t in tables(block(doc, "unix")):
        for r in t:
            if r.get("interpreter") == "micropython":
                put(r["benchmark"], "unix_us", number(r.get("median µs", "")))
    for t in tables(block(doc, "qemu")):
        for r in t:
            if "instructions/call" in r:
                put(r["case"], "qemu_instructions", number(r["instructions/call"]))
    for t in tables(block(doc, "pico")):
        for r in t:
            if "RP2040 cycles" in r:
                put(r["benchmark"], "pico_cycles", number(r["RP2040 cycles"]))
    return out


def _fmt(v: float | None, digits: int = 0) -> str:
    if v is None:
        return ""
    return f"{v:,.{digits}f}".replace(",", " ")


def summary(doc: str) -> str:
    """The summary block's text: the three columns per benchmark, the ratios, the loads."""
    fig = figures(doc)
    lines = ["| benchmark | unix port µs | qemu instructions | RP2040 cycles | RP2040 cycles per "
             "qemu instruction | RP2040 / unix port |", "|---|---:|---:|---:|---:|---:|"]
    ratios = []
    for name, f in fig.items():
        u, q, p = f.get("unix_us"), f.get("qemu_instructions"), f.get("pico_cycles")
        cpi = p / q if p and q else None
        if cpi is not None:
            ratios.append(cpi)
        slow = p / 125.0 / u if p and u else None      # 125 cycles per µs
        lines.append(f"| {name} | {_fmt(u, 1)} | {_fmt(q)} | {_fmt(p)} | "
                     f"{'' if cpi is None else f'{cpi:.2f}'} | "
                     f"{'' if slow is None else f'{slow:.0f}×'} |")
    lines.append("")
    if ratios:
        s = sorted(ratios)
        lines.append(f"RP2040 cycles per qemu instruction over the {len(s)} benchmarks measured on "
                     f"both: median {s[len(s) // 2]:.2f}, from {s[0]:.2f} to {s[-1]:.2f}.")
        lines.append("")
    lines += ["| firmware load (50 Hz cycle + 500 Hz axis loop) | qemu board, mean | "
              "qemu board, + collecting | qemu board, worst period + a collection | "
              "RP2040, mean busy | RP2040, needed | RP2040, worst period |",
              "|---|---:|---:|---:|---:|---:|---:|"]
    qemu = {}
    for t in tables(block(doc, "qemu")):
        for r in t:
            if "mean busy" in r:
                qemu[r[next(iter(r))]] = r
    pico = {}
    for t in tables(block(doc, "pico")):
        for r in t:
            if "mean busy" in r:
                pico[r[next(iter(r))]] = r
    for state in sorted(set(qemu) | set(pico)):
        q = qemu.get(state, {})
        p = pico.get(state, {})
        lines.append(f"| {state} | {q.get('mean busy', '')} | {q.get('+ collecting', '')} | "
                     f"{q.get('worst period + a collection', '')} | {p.get('mean busy', '')} | "
                     f"{p.get('needed', '')} | {p.get('worst period', '')} |")
    lines += ["", "Sources, each the latest run of its tool:"]
    for target, what in (("unix", "unix port (`make bench`)"), ("qemu", "qemu board (`make bench-board`)"),
                         ("pico", "RP2040 (`make bench-pico`)")):
        lines.append(f"- {what}: {stamp(block(doc, target)) or 'not measured'}")
    return "\n".join(lines)


def replace_block(doc: str, begin: str, end: str, text: str) -> str:
    """doc with text between the markers begin and end (both appended when missing)."""
    if begin not in doc:
        doc += f"\n{begin}\n{end}\n"
    return re.sub(re.escape(begin) + ".*?" + re.escape(end), lambda m: f"{begin}\n{text}\n{end}",
                  doc, flags=re.S)


def update(path: Path) -> None:
    """Rebuild the summary block of the file at path (appended when it has none)."""
    doc = path.read_text()
    path.write_text(replace_block(doc, BEGIN, END, summary(doc)))
