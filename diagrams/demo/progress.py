"""What ``robogp demo`` shows on the terminal as it runs: a tqdm bar on each long stage
(camera frames rendered, models trained, seconds simulated, swing-ups run), a line for
each short one, on stderr, and the headline's summary in aligned lines on stdout at the
end. `SILENT` (the library's default) shows nothing.
"""

import sys
from collections.abc import Iterable, Iterator, Sequence
from typing import TypeVar

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, EventStatus
from tqdm import tqdm

Item = TypeVar("Item")


class DemoProgress:
    """The demo's terminal output; quiet: none at all."""

    def __init__(self, quiet: bool = False):
        self.quiet = quiet

    def stage(self, text: str) -> None:
        """One line for a stage without a bar, e.g. "ur10: models loaded from the cache"."""
        if not self.quiet:
            tqdm.write(text, file=sys.stderr)

    def items(self, iterable: Iterable[Item], description: str, unit: str, total: int | None = None
              ) -> Iterator[Item]:
        """`iterable` with a bar of its items (e.g. camera frames, swing-ups)."""
        return iter(tqdm(iterable, desc=description, unit=unit, total=total, disable=self.quiet,
                         file=sys.stderr, dynamic_ncols=True))

    def steps(self, description: str, names: Sequence[str]) -> "Steps":
        """A bar over the named steps of a stage (e.g. the models' training)."""
        return Steps(description, names, self.quiet)

    def simulation(self, simulator: Simulator) -> "SimulationProgress":
        """Bars of simulated seconds on `simulator` (a monitor on it until `close`)."""
        return SimulationProgress(simulator, self.quiet)

    def summary(self, rows: Sequence[tuple[str, str]]) -> None:
        """(label, value) rows, the values aligned, on stdout."""
        if self.quiet or not rows:
            return
        width = max(len(label) for label, _ in rows)
        print("\n".join(f"{label:<{width}}  {value}" for label, value in rows), flush=True)


SILENT = DemoProgress(quiet=True)


class Steps:
    """A bar over named steps: `done()` after each shows the next one's name; the bar
    closes after the last."""

    def __init__(self, description: str, names: Sequence[str], quiet: bool):
        self._names = list(names)
        self._bar = tqdm(total=len(self._names), desc=description, unit="step", disable=quiet, file=sys.stderr,
                         dynamic_ncols=True, postfix=self._names[0] if self._names else None)

    def done(self) -> None:
        self._bar.update()
        if self._bar.n < len(self._names):
            self._bar.set_postfix_str(self._names[self._bar.n])
        else:
            self._bar.close()


class SimulationProgress:
    """One bar at a time of a simulator's time: `stage(name, until)` closes the last bar
    and opens one from the present time to `until` [s], which a monitor on the simulator
    moves as it steps; `close` removes the monitor."""

    def __init__(self, simulator: Simulator, quiet: bool):
        self._simulator, self._quiet = simulator, quiet
        self._bar: tqdm | None = None
        self._start = 0.0
        if not quiet:
            simulator.set_monitor(self._monitor)

    def stage(self, description: str, until: float) -> None:
        if self._quiet:
            return
        self._close_bar()
        self._start = self._simulator.get_context().get_time()
        self._bar = tqdm(total=round(until - self._start, 3), desc=description, unit="sim s", file=sys.stderr,
                         dynamic_ncols=True, bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} simulated s "
                                                        "[{elapsed}<{remaining}]")

    def close(self) -> None:
        if self._quiet:
            return
        self._close_bar()
        self._simulator.clear_monitor()

    def _monitor(self, context: Context) -> EventStatus:
        if self._bar is not None:
            self._bar.update(min(context.get_time() - self._start, self._bar.total) - self._bar.n)
        return EventStatus.DidNothing()

    def _close_bar(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
