"""Progress where the output is not a terminal (docs/cli.md, "Progress"): one line per quarter
of each long stage on standard error, with the elapsed time and the time left extrapolated
from the rate so far (a stage that took 10 s for a quarter has 30 s left)."""

from __future__ import annotations

import io

from rich.console import Console

from safetykit.cli.console import LineProgress, progress_factory


def test_a_stage_reports_each_quarter_and_its_end_with_the_time_left():
    out, now = io.StringIO(), [0.0]
    lines = LineProgress(out, clock=lambda: now[0])
    advance = lines.stage("sensitivity", 400)
    for _ in range(40):  # 10 episodes per second of the fake clock
        now[0] += 1.0
        advance(10)
    text = out.getvalue().splitlines()
    assert text == [
        "safetykit: sensitivity 25% (100 of 400 episodes), 10 s elapsed, about 30 s left",
        "safetykit: sensitivity 50% (200 of 400 episodes), 20 s elapsed, about 20 s left",
        "safetykit: sensitivity 75% (300 of 400 episodes), 30 s elapsed, about 10 s left",
        "safetykit: sensitivity done (400 episodes) in 40 s",
    ]


def test_a_jump_past_several_quarters_writes_one_line():
    out = io.StringIO()
    advance = LineProgress(out, clock=lambda: 5.0).stage("simulation", 8)
    advance(7)
    advance(1)
    assert len(out.getvalue().splitlines()) == 2  # 87 % (one line for three quarters), done


def test_a_console_that_is_not_a_terminal_gets_lines_on_the_given_stream():
    stream = io.StringIO()
    progress, factory = progress_factory(Console(file=io.StringIO()), stream=stream)
    with progress:
        factory("simulation", 2)(2)
    assert stream.getvalue().startswith("safetykit: simulation done (2 episodes)")
