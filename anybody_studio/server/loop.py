"""The studio's main loop: apply queued commands, keep simulated time in step with the wall clock, render.

Each iteration drains the command queue (commands are applied between control ticks), runs as many control
ticks as the wall clock (times the speed) asks for, and pushes a frame to the browsers at ``render_hz``.
It measures what a tick and a frame cost and the real-time factor actually achieved, for the GUI and the log.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

from anybody_studio.robot import facts as F
from anybody_studio.server.commands import CommandQueue

log = logging.getLogger("anybody_studio.studio")


@dataclass(frozen=True)
class LoopStats:
    """Averages over the last measurement window (about one second)."""

    tick_ms: float = 0.0
    """Mean wall time of one control tick (policy + 4 physics steps + targets), milliseconds."""
    tick_ms_max: float = 0.0
    """Slowest tick in the window."""
    tick_ms_worst: float = 0.0
    """Slowest tick since the loop started."""
    tick_cpu_ms: float = 0.0
    """Mean CPU time of the loop thread per tick (below tick_ms when other processes take the cores)."""
    render_ms: float = 0.0
    """Mean Python-side cost of pushing one frame to the browsers (wall time)."""
    render_cpu_ms: float = 0.0
    """Mean CPU time of the loop thread per frame."""
    realtime_factor: float = 0.0
    """Simulated seconds per wall-clock second achieved (equals the speed when the loop keeps up)."""
    headroom: float = 0.0
    """How many times faster than real time the ticks alone could run (CONTROL_DT / tick cost)."""
    ticks: int = 0
    """Control ticks since start."""
    behind: bool = False
    """The loop dropped simulated time to stay responsive (it could not keep up with the speed asked)."""


class RealTimeLoop:
    """Drives a session from one thread (the only thread that touches physics and policy)."""

    def __init__(
        self,
        session,
        queue: CommandQueue,
        render: Callable[[LoopStats], None] | None = None,
        render_hz: float = 30.0,
        window_s: float = 1.0,
        log_every_s: float = 10.0,
        max_lag_s: float = 0.1,
        clock: Callable[[], float] = time.perf_counter,
        cpu_clock: Callable[[], float] = time.thread_time,
    ):
        self.session = session
        self.queue = queue
        self.render = render
        self.render_period = 1.0 / render_hz
        self.window_s = window_s
        self.log_every_s = log_every_s
        self.max_lag_s = max_lag_s
        self.clock = clock
        self.cpu_clock = cpu_clock
        self.stats = LoopStats()
        self._budget = 0.0
        self._last = None
        self._next_render = 0.0
        self._next_log = 0.0
        self._window_start = None
        self._win_ticks = 0
        self._win_tick_time = 0.0
        self._win_tick_max = 0.0
        self._win_tick_cpu = 0.0
        self._win_render_cpu = 0.0
        self._win_frames = 0
        self._win_render_time = 0.0
        self._win_sim_time = 0.0
        self._win_behind = False
        self._worst_tick = 0.0
        self._stop_requested = False

    # -------------------------------------------------------------------------------------- one pass
    def apply_commands(self) -> int:
        commands = self.queue.drain()
        for c in commands:
            self.session.apply(c)
        return len(commands)

    def _timed_tick(self) -> None:
        t0, c0 = self.clock(), self.cpu_clock()
        self.session.tick()
        cost = self.clock() - t0
        self._win_tick_cpu += self.cpu_clock() - c0
        self._win_ticks += 1
        self._win_tick_time += cost
        self._win_tick_max = max(self._win_tick_max, cost)
        self._worst_tick = max(self._worst_tick, cost)
        self._win_sim_time += F.CONTROL_DT

    def run_once(self) -> float:
        """One iteration; returns how long the caller may sleep before the next one (seconds)."""
        now = self.clock()
        if self._last is None:
            self._last = self._window_start = now
            self._next_log = now + self.log_every_s
        dt, self._last = now - self._last, now
        ticks_before = self.session.ticks
        self.apply_commands()
        manual = self.session.ticks - ticks_before  # StepOnce commands
        self._win_sim_time += manual * F.CONTROL_DT
        if self.session.playing:
            self._budget += dt * self.session.speed
            if self._budget > self.max_lag_s * max(self.session.speed, 1.0):
                self._budget = F.CONTROL_DT
                self._win_behind = True
            while self._budget >= F.CONTROL_DT:
                self._timed_tick()
                self._budget -= F.CONTROL_DT
                if self.clock() - now > self.render_period:
                    break  # stay responsive; the remaining budget carries over
        else:
            self._budget = 0.0
        now = self.clock()
        if self.render is not None and now >= self._next_render:
            self._next_render = max(self._next_render + self.render_period, now)
            t0, c0 = self.clock(), self.cpu_clock()
            self.render(self.stats)
            self._win_render_time += self.clock() - t0
            self._win_render_cpu += self.cpu_clock() - c0
            self._win_frames += 1
        self._close_window(self.clock())
        until_tick = (F.CONTROL_DT - self._budget) / max(self.session.speed, 1e-3) if self.session.playing else 0.01
        return max(0.0, min(until_tick, self._next_render - self.clock(), 0.01))

    def _close_window(self, now: float) -> None:
        span = now - self._window_start
        if span < self.window_s:
            return
        n = self._win_ticks
        tick = self._win_tick_time / n if n else 0.0
        self.stats = LoopStats(
            tick_ms=tick * 1e3,
            tick_ms_max=self._win_tick_max * 1e3,
            tick_ms_worst=self._worst_tick * 1e3,
            tick_cpu_ms=self._win_tick_cpu / n * 1e3 if n else 0.0,
            render_ms=self._win_render_time / self._win_frames * 1e3 if self._win_frames else 0.0,
            render_cpu_ms=self._win_render_cpu / self._win_frames * 1e3 if self._win_frames else 0.0,
            realtime_factor=self._win_sim_time / span,
            headroom=F.CONTROL_DT / tick if tick > 0 else 0.0,
            ticks=self.session.ticks,
            behind=self._win_behind,
        )
        self._window_start = now
        self._win_ticks = self._win_frames = 0
        self._win_tick_time = self._win_tick_max = self._win_tick_cpu = 0.0
        self._win_render_time = self._win_render_cpu = self._win_sim_time = 0.0
        self._win_behind = False
        if now >= self._next_log:
            self._next_log = now + self.log_every_s
            s = self.stats
            log.info(
                "tick %.2f ms (cpu %.2f, max %.2f, %.0fx real-time headroom), frame %.2f ms (cpu %.2f), real-time factor %.2f%s",
                s.tick_ms,
                s.tick_cpu_ms,
                s.tick_ms_max,
                s.headroom,
                s.render_ms,
                s.render_cpu_ms,
                s.realtime_factor,
                " (behind)" if s.behind else "",
            )

    # ------------------------------------------------------------------------------------- forever
    def request_stop(self) -> None:
        """End :meth:`run` within one pause (at most 10 ms); safe in a signal handler: it only sets a flag.

        The loop takes no lock between passes, so a handler that interrupts it anywhere cannot deadlock on one
        (as ``Event.set`` could, interrupting this thread inside that event's ``wait``).
        """
        self._stop_requested = True

    def run(self) -> None:
        """Loop until :meth:`request_stop` is called."""
        while not self._stop_requested:
            pause = self.run_once()
            if pause > 0:
                time.sleep(pause)
