"""The lockstep bench's bookkeeping, without ROS: the reference track, the gate that
decides when a period may step, and real-time pacing.

Time is integer nanoseconds on the plant's grid: period k starts at ``t0 + k * period``.
"""
from __future__ import annotations

import time
from bisect import bisect_right
from typing import Generic, Sequence, TypeVar

T = TypeVar('T')


class ReferenceTrack(Generic[T]):
    """The newest reference trajectory, sampled and held: the reference at t is its newest
    point at or before t, once a point at or after t has arrived (the trajectory covers
    t). Each trajectory replaces the one before (it starts at the plant's present)."""

    def __init__(self) -> None:
        self.stamps: list[int] = []
        self.points: list[T] = []

    def replace(self, stamps: Sequence[int], points: Sequence[T]) -> None:
        """A new trajectory: its points' instants [ns] and the points."""
        if points:
            self.stamps, self.points = list(stamps), list(points)

    def ends_before(self, ns: int) -> bool:
        """True if a trajectory has arrived and ends before ``ns`` (it ran out)."""
        return bool(self.stamps) and self.stamps[-1] < ns

    def at(self, ns: int) -> T | None:
        """The reference at ``ns``, or None if the trajectory does not cover it."""
        stamps = self.stamps
        if not stamps or stamps[-1] < ns or stamps[0] > ns:
            return None
        return self.points[bisect_right(stamps, ns) - 1]


class LockstepGate(Generic[T]):
    """Period k steps once the command stamped t_k is in and, when a reference is
    expected, the reference covers t_k. A repeat for t_k-1 (the answer to a re-sent
    state, after the first answer stepped the period) is ignored and counted in
    ``repeats``; commands stamped otherwise are counted stale."""

    def __init__(self, t0_ns: int, period_ns: int) -> None:
        self.t0_ns, self.period_ns = t0_ns, period_ns
        self.steps = 0
        self.pending: tuple[float, float] | None = None  # the command of t_k
        self.stale = 0
        self.repeats = 0
        self.track: ReferenceTrack[T] = ReferenceTrack()

    @property
    def now_ns(self) -> int:
        """Stamp of t_k [ns]: t0 + k periods, exactly."""
        return self.t0_ns + self.steps * self.period_ns

    def offer(self, stamp_ns: int, volts: tuple[float, float]) -> bool:
        """A command arrived; False (and counted: a repeat or stale) if it is not for
        t_k."""
        if stamp_ns != self.now_ns:
            if self.steps and stamp_ns == self.now_ns - self.period_ns:
                self.repeats += 1
            else:
                self.stale += 1
            return False
        self.pending = volts
        return True

    def take(self, reference_expected: bool) -> tuple[tuple[float, float], T | None] | None:
        """(command, reference) of t_k if the period may step now (the step is then
        counted), else None."""
        if self.pending is None:
            return None
        ref = self.track.at(self.now_ns)
        if ref is None and reference_expected:
            return None
        volts, self.pending = self.pending, None
        self.steps += 1
        return volts, ref


class Pacer:
    """Holds simulated time to ``factor`` x wall time (0: as fast as possible), counting
    from the first period paced; sleeps off any lead beyond ``slack`` seconds."""

    def __init__(self, factor: float, slack: float = 1e-3) -> None:
        self.factor, self.slack = factor, slack
        self.origin: tuple[float, float] | None = None  # (wall, sim) of the first period

    def start(self, sim_t: float) -> None:
        """Mark the first period (pacing counts from here, not from start-up)."""
        if self.origin is None:
            self.origin = (time.monotonic(), sim_t)

    def pace(self, sim_t: float) -> None:
        """Sleep until wall time has caught up with simulated time ``sim_t`` [s]."""
        if self.factor <= 0.0 or self.origin is None:
            return
        wall0, sim0 = self.origin
        ahead = (sim_t - sim0) / self.factor - (time.monotonic() - wall0)
        if ahead > self.slack:
            time.sleep(ahead)
