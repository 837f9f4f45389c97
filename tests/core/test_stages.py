"""Stage timing: stages report to the watcher in force, and cost nothing without one."""

from __future__ import annotations

import time

import pytest

from gcs.core.stages import StageWatcher, advance, counted, stage, watching
from gcs.errors import InternalError


class Recorder(StageWatcher):
    def __init__(self) -> None:
        super().__init__()
        self.events: list[tuple] = []

    def started(self, name, total):
        self.events.append(("start", name, total))

    def advanced(self, name, done):
        self.events.append(("advance", name, done))

    def ended(self, name):
        self.events.append(("end", name))


def test_stages_time_and_count_items_in_order():
    rec = Recorder()
    with watching(rec):
        with stage("read"):
            time.sleep(0.02)
        assert list(counted("revise", "ab", total=2)) == ["a", "b"]
        with stage("read"):
            pass
    assert list(rec.times) == ["read", "revise"]
    assert rec.times["read"].wall_s >= 0.02
    assert rec.events == [("start", "read", None), ("end", "read"),
                          ("start", "revise", 2), ("advance", "revise", 1),
                          ("advance", "revise", 2), ("end", "revise"),
                          ("start", "read", None), ("end", "read")]


def test_a_nested_stage_counts_its_own_items_and_the_outer_one_goes_on():
    rec = Recorder()
    with watching(rec), stage("plan", total=3):
        advance()
        with stage("inner"):
            advance()
        advance()
    assert ("advance", "inner", 1) in rec.events
    assert [e for e in rec.events if e[:2] == ("advance", "plan")] == [
        ("advance", "plan", 1), ("advance", "plan", 2)]


def test_without_a_watcher_stages_do_nothing():
    with stage("read", total=1):
        advance()
    assert list(counted("x", [1, 2])) == [1, 2]


def test_a_stage_that_raises_still_ends():
    rec = Recorder()
    try:
        with watching(rec), stage("read"):
            raise ValueError
    except InternalError as e:  # a fault inside a stage is gcs's own, named by the stage
        assert isinstance(e.__cause__, ValueError) and e.stage == "read"
    assert rec.events[-1] == ("end", "read")
    assert rec.current is None


def test_a_stage_names_a_fault_in_it_and_lets_the_user_s_errors_through():
    from gcs.core.trajectory import Trajectory
    from gcs.errors import InputError, TrajectoryError
    from tests.tracks import ORIGIN

    with pytest.raises(InternalError, match=r"^internal error in retime \(v\): time goes "
                                             r"backwards at point 1 .* -- please report this$"):
        with stage("retime"):
            Trajectory([1.0, 0.0], [[0, 0, 0], [1, 0, 0]], ORIGIN, "v")
    with pytest.raises(TrajectoryError), stage("read", reads_input=True):
        Trajectory([1.0, 0.0], [[0, 0, 0], [1, 0, 0]], ORIGIN, "v")
    with pytest.raises(InputError, match="pads too close"), stage("plan"):
        raise InputError("pads too close")
