"""host/bench_pico.py's scripts as the Pico runs them: few enough cases for its heap."""
from host import bench_pico

from conftest import ROOT


def test_board_scripts_draw_at_most_the_pico_cases(monkeypatch):
    # the scripts ask benchkit.cases(1000) / (300); on the Pico each must get CASES (200
    # kinematics poses and their fk ran the Pico's heap out: MemoryError in the bench), and
    # JOGS jog cases (60 Jog objects did too)
    monkeypatch.syspath_prepend(str(ROOT / "bench"))
    import benchkit
    monkeypatch.setattr(benchkit, "BOARD", True)
    monkeypatch.setattr(benchkit, "BOARD_CASES", benchkit.BOARD_CASES)    # restored after
    monkeypatch.setattr(benchkit, "BOARD_JOGS", benchkit.BOARD_JOGS)
    measure = benchkit.measure
    for name in bench_pico.SCRIPTS:
        src = bench_pico.board_source(name)
        end = src.index("benchkit.measure = _board_measure")
        exec(compile(src[:end], name, "exec"), {})      # the prelude, as the board runs it
        benchkit.measure = measure
        assert benchkit.cases(1000) == benchkit.cases(300) == bench_pico.CASES
        assert benchkit.cases(200, benchkit.BOARD_JOGS) == bench_pico.JOGS


def test_write_replaces_the_pico_block_and_rebuilds_the_summary(tmp_path):
    # --write had never run: `re` was not imported, and a 3-minute measurement was lost
    doc = tmp_path / "performance.md"
    doc.write_text((ROOT / "docs" / "performance.md").read_text())
    before = doc.read_text()
    bench_pico.write_doc("Measured today: a new table", doc)
    after = doc.read_text()
    assert after.count(bench_pico.BEGIN) == after.count(bench_pico.END) == 1
    block = after.split(bench_pico.BEGIN)[1].split(bench_pico.END)[0]
    assert block.strip() == "Measured today: a new table"
    outside = before.split(bench_pico.BEGIN)[0]
    assert after.startswith(outside[:outside.find("<!--")])     # the text before is kept
