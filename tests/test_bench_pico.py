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
