"""The progress line of the long-running tools: counts, fractions, and an ETA only once it means something."""

from trainbridge_ros.tools.progress import Progress


def test_the_eta_waits_for_a_twentieth_of_the_work_and_the_line_says_fractions(capsys):
    line = Progress("sweep", 20)
    line(0.2)  # 1 % after the start-up: the pace so far says nothing yet
    line(2.5)
    line(20)
    first, middle, last = capsys.readouterr().err.splitlines()
    assert "1 % of 20" in first and "ETA" not in first
    assert "12 % of 20" in middle and "ETA" in middle
    assert "20/20" in last and "ETA" not in last
