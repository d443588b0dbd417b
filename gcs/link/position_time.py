"""Each vehicle's own time for its positions: LOCAL_POSITION_NED's ``time_boot_ms`` on the link's clock.

A vehicle stamps each position with its time since boot; the link maps that onto its own clock
with one offset per vehicle, the smallest (arrival time - boot time) seen over the last one to
two windows (``window_s``): the offset of the report that came quickest. A position's time on the
link clock is its boot time plus that offset, and its age at a tick is the tick's time minus
that. So a report that queued in a socket while the GCS was starved, or that the network held
back, is as old as it is, not "half a tick" (the loop's guess from positions changing, before).
What no one-way stamp can show is the least delay itself (that would take a clock exchange,
TIMESYNC): ages count from the quickest report of the last few seconds.

The window lets the offset follow a vehicle whose clock runs at another rate than ours (a
sped-up simulation that falls behind its pace, a crystal's drift): the error is at most the
drift over two windows. A boot time that goes back by more than ``REBOOT_S`` is a reboot: the
offset starts anew. A ``time_boot_ms`` of 0 (a peer that does not stamp its positions) is dated
on arrival.
"""

from __future__ import annotations

import math

__all__ = ["REBOOT_S", "BootClock"]

REBOOT_S = 1.0  # a boot time this much older than the newest seen: the vehicle restarted


class BootClock:
    """One vehicle's boot time -> the link's clock (see the module's docstring)."""

    __slots__ = ("window_s", "_cur", "_prev", "_since", "newest_boot_s")

    def __init__(self, window_s: float = 2.0) -> None:
        self.window_s = window_s
        self.reset()

    def reset(self) -> None:
        self._cur = math.inf  # least (arrival - boot) in the current window
        self._prev = math.inf  # ... in the window before
        self._since = -math.inf  # when the current window began (link clock)
        self.newest_boot_s = -math.inf  # the newest boot time seen

    def is_reboot(self, boot_s: float) -> bool:
        return boot_s < self.newest_boot_s - REBOOT_S

    def is_stale(self, boot_s: float) -> bool:
        """Older than a report already taken (a reordered datagram), and not a reboot."""
        return self.newest_boot_s - REBOOT_S <= boot_s < self.newest_boot_s

    def to_link(self, boot_s: float, arrived_s: float) -> float:
        """The link-clock time of a report stamped ``boot_s`` that arrived at ``arrived_s``."""
        if boot_s <= 0.0:
            return arrived_s
        if self.is_reboot(boot_s):
            self.reset()
        self.newest_boot_s = max(self.newest_boot_s, boot_s)
        if arrived_s - self._since >= self.window_s:
            # a new window; after a silence of two windows or more the old one says nothing
            self._prev = self._cur if arrived_s - self._since < 2.0 * self.window_s else math.inf
            self._cur = math.inf
            self._since = arrived_s
        d = arrived_s - boot_s
        if d < self._cur:
            self._cur = d
        return boot_s + min(self._cur, self._prev)
