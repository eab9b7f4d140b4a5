"""The turn-round study of the improved line law (issue 15): metric, worst starts, outputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrover.studies import turns as ts


def test_worst_after_fifth_by_hand():
    """Line (0,0) -> (0,-4): along-track = -y, cross-track = x (left of the travel)."""
    t = np.arange(6) * 1.0
    along = np.array([0.0, 0.5, 0.8, 1.5, 3.0, 4.0])
    lat = np.array([0.9, 0.7, 0.2, -0.1, 0.05, 0.0])
    xy = np.stack([lat, -along], -1)[:, None, :]
    xy2 = np.concatenate([xy, xy], 1)
    w = ts.worst_after_fifth(t, xy2, np.array([4.0, 3.0]), (0.0, -4.0))
    assert w[0] == pytest.approx(0.2)  # from along >= 0.8 (t = 2) to t = 4
    assert w[1] == pytest.approx(0.2)
    never = np.stack([lat, np.full(6, 0.5)], -1)[:, None, :]  # always behind P1
    assert ts.worst_after_fifth(t, never, np.array([np.nan]), (0.0, -4.0))[0] == math.inf
    # never reached: up to the end of the record
    w = ts.worst_after_fifth(t, xy, np.array([np.nan]), (0.0, -4.0))
    assert w[0] == pytest.approx(0.2)


def test_turn_starts_are_abeam_of_p1_all_round():
    s0, h = ts.turn_starts([-1.0, 0.5], 8, (3.0, 4.0))
    assert s0.shape == (16, 8)
    np.testing.assert_allclose(h, np.arange(8) * np.pi / 4)
    phi = math.atan2(4.0, 3.0)
    along = s0[:, 0] * math.cos(phi) + s0[:, 1] * math.sin(phi)
    lat = -s0[:, 0] * math.sin(phi) + s0[:, 1] * math.cos(phi)
    np.testing.assert_allclose(along, 0.0, atol=1e-12)
    np.testing.assert_allclose(lat, np.repeat([-1.0, 0.5], 8))
    np.testing.assert_allclose(s0[:8, 2] - phi, h)
    assert np.all(s0[:, 3] == np.pi / 2) and np.all(s0[:, 4:] == 0.0)


#: the worst starts of the law before issue 15 in the study (offset [m], heading from the
#: line's direction [deg]): 1 m off heading straight away (both sides), on P1 heading across
#: and back, 0.25-0.5 m off heading away, 1 m off heading along the line, and the issue's
#: start (0.4 m left, heading 0.5 rad from +x, i.e. 118.6 deg from the line's -y).
WORST = ((1.0, 90.0), (-1.0, 270.0), (0.0, 105.0), (0.25, 105.0), (-0.25, 255.0),
         (0.5, 90.0), (1.0, 0.0), (0.4, math.degrees(0.5 + math.pi / 2)))


def test_planned_turns_on_the_worst_starts():
    """DONE criterion of issue 15 on the study's worst starts: before, each is more than
    0.15 m off the line after a fifth of it; with planned turns each stays within 0.15 m
    and reaches P2; no fall."""
    line = ts.LINE
    phi = math.atan2(line[1], line[0])
    left = np.array([-math.sin(phi), math.cos(phi)])
    s0 = np.array([[*(o * left), phi + math.radians(h), np.pi / 2, 0, 0, 0, 0]
                   for o, h in WORST])
    r = ts.run_starts(s0, line)
    before, planned = 0, 1
    assert np.all(r["worst"][before] > ts.CRITERION), r["worst"][before]
    assert np.all(r["worst"][planned] <= ts.CRITERION), r["worst"][planned]
    assert not r["fell"].any()
    assert np.all(np.isfinite(r["time_to_goal"][planned]))
    assert np.all(r["time_to_goal"][planned] < 15.0)
    assert np.all(r["max_lean"][planned] < 0.3)


def _fake_study() -> ts.TurnStudy:
    rng = np.random.default_rng(1)
    shape = (2, 3, 4)
    return ts.TurnStudy((0.0, -4.0), np.array([-1.0, 0.0, 1.0]),
                        np.arange(4) * np.pi / 2, tuple(ts.LAWS), rng.uniform(0, 1, shape),
                        rng.uniform(5, 9, shape), np.zeros(shape, bool),
                        rng.uniform(0, 0.2, shape))


def test_table_summary_and_reproducible_svg(tmp_path):
    st = _fake_study()
    md = ts.table_markdown(st)
    rows = md.split("\n")
    assert len(rows) == 2 + 3 * 2 + 2
    assert all(r.count("|") == rows[0].count("|") for r in rows)
    k = int(np.argmax(st.worst[1, 2]))
    assert f"| +1.00 | planned turns | {st.worst[1, 2, k]:.3f} | {90 * k} |" in md
    s = ts.summary(st)
    assert s["planned turns"]["worst_after_fifth"] == pytest.approx(st.worst[1].max())
    assert s["planned turns"]["within_criterion"] == int(np.sum(st.worst[1] <= 0.15))
    paths = ts.write(st, tmp_path / "a")
    ts.write(st, tmp_path / "b")
    svg = [(tmp_path / d / "line-turns.svg").read_bytes() for d in "ab"]
    assert svg[0] == svg[1]  # fixed hash salt, no date
    assert b"<svg" in svg[0]
    doc = ts.document(st)
    assert md in doc and "goal_tolerance = 0.05 m" in doc and "(line-turns.svg)" in doc
    assert paths[0].read_text().endswith(doc + "\n")
    tot = ts.totals_markdown(st).split("\n")
    assert tot[:2] == rows[:2] and tot[2:] == rows[-2:]


def test_main_rejects_an_unwritable_out(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("")
    assert ts.main(["--out", str(f / "sub")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: cannot write to") and err.count("\n") == 1


@pytest.mark.parametrize("args", [["--bogus"], ["--offsets", "x"], ["--headings", "0"],
                                  ["--line", "1,x"], ["--line", "0,0"], ["--line", "1"],
                                  ["--line", "inf,1"], ["--set", "k3=1"], ["--set", "join_band"],
                                  ["--set", "join_band=x"], ["--set", "join_band=-1"],
                                  ["--set", "turn_planning=0"], ["--set", "v_turn_min=2"],
                                  ["--robot", "wheel"]])
def test_main_bad_arguments_one_line_exit_2(args, capsys):
    assert ts.main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and err.count("\n") == 1


#: The law of issue 15 before the short-line plan: no aim cap, turns at 0.3 m/s.
BEFORE_SHORT = {"join_fraction": 0.0, "v_turn_min": 0.3}
#: Starts on short lines that the law before the short-line plan failed (measured with
#: `python -m gyrover.studies.turns --line 2,0` and `--line 3,0` on it): (line end, offset
#: [m], heading from the line's direction [deg]). 1 m off heading straight away and
#: forward-away, 1 m off heading along the line, on P1 heading forward-away (2 m line);
#: 1 m off heading forward-away (3 m line).
SHORT = (((2.0, 0.0), 1.0, 90.0), ((2.0, 0.0), -1.0, 300.0), ((2.0, 0.0), -1.0, 0.0),
         ((2.0, 0.0), 0.0, 60.0), ((3.0, 0.0), 1.0, 60.0))


def _starts(line, items):
    phi = math.atan2(line[1], line[0])
    left = np.array([-math.sin(phi), math.cos(phi)])
    return np.array([[*(o * left), phi + math.radians(h), np.pi / 2, 0, 0, 0, 0]
                     for o, h in items])


@pytest.mark.parametrize("line", [(2.0, 0.0), (3.0, 0.0)])
def test_planned_turns_hold_on_short_lines(line):
    """Issue 15 on the 2 m and 3 m lines: starts that the law before the short-line plan
    (``BEFORE_SHORT``) leaves more than 0.15 m off the line after a fifth of it stay within
    0.15 m with the default plan, reach P2 and do not fall."""
    items = [(o, h) for ln, o, h in SHORT if ln == line]
    s0 = _starts(line, items)
    now = ts.run_starts(s0, line)
    before = ts.run_starts(s0, line, gains=BEFORE_SHORT)
    planned = 1
    assert np.all(before["worst"][planned] > ts.CRITERION), before["worst"][planned]
    assert np.all(now["worst"][planned] <= ts.CRITERION), now["worst"][planned]
    assert not now["fell"].any()
    assert np.all(np.isfinite(now["time_to_goal"][planned]))
    assert np.all(now["max_lean"][planned] < 0.3)


#: Full robot (``--robot full``, docs/full-robot.md), the issue's 4 m line: starts the law
#: before issue 15 leaves more than 0.15 m off after a fifth of the line (1 m off heading
#: along the line, 0.5 m off heading back and away, the issue's start).
FULL = ((-1.0, 0.0), (0.5, 135.0), (0.4, math.degrees(0.5 + math.pi / 2)))


def test_planned_turns_on_the_full_robot():
    """Issue 15's "same for --robot full" on three of the study's starts (docs/full-robot.md,
    "Planned turns"): with planned turns each stays within 0.15 m after a fifth of the line
    and reaches P2 within 20 s; before, each is more than 0.15 m off; nothing ends early."""
    r = ts.run_starts_full(_starts(ts.LINE, FULL), ts.LINE, duration=20.0)
    before, planned = 0, 1
    assert np.all(r["worst"][before] > ts.CRITERION), r["worst"][before]
    assert np.all(r["worst"][planned] <= ts.CRITERION), r["worst"][planned]
    assert not r["fell"].any()
    assert np.all(np.isfinite(r["time_to_goal"][planned]))


def test_join_along_by_hand():
    """The along-track coordinate of the last sample more than 0.15 m off, up to P2."""
    t = np.arange(6) * 1.0
    along = np.array([0.0, 0.5, 0.8, 1.5, 3.0, 4.0])
    lat = np.array([0.9, 0.7, 0.2, -0.1, 0.05, 0.0])
    xy = np.stack([lat, -along], -1)[:, None, :]
    assert ts.join_along(t, xy, np.array([4.0]), (0.0, -4.0))[0] == pytest.approx(0.8)
    assert ts.join_along(t, xy, np.array([1.0]), (0.0, -4.0))[0] == pytest.approx(0.5)
    inside = np.stack([0.1 * lat, -along], -1)[:, None, :]
    assert ts.join_along(t, inside, np.array([np.nan]), (0.0, -4.0))[0] == -math.inf
