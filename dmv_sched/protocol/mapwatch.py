"""Whether a landmark-aided agent has its map: said once, and kept in the diagnostics.

An agent with ``use_landmarks`` fuses sightings of surveyed landmarks only once the map
(``/landmarks``, latched) has arrived; without it every sighting is an unknown target and
the robot runs without aiding. Before, nothing said so. :class:`MapWatch` counts message
time from the first input the agent processed; once ``wait_s`` of it has passed without
a map, :meth:`MapWatch.check` returns the warning (once, for the log), and
:attr:`MapWatch.missing_s` holds how long it has been missing (an input of
:func:`~.health.assess`, which ranks it a WARN with the reason) until the map arrives.
Times: int nanoseconds of message time.
"""

from __future__ import annotations

#: How much message time an agent with use_landmarks runs without a map before it says so
#: [s]. The map is latched and normally arrives before the first input; 5 s also covers a
#: player that publishes it just after the replay started.
MAP_WAIT_S = 5.0


class MapWatch:
    """The landmark map's arrival, for an agent that wants it (see the module docstring)."""

    def __init__(self, wanted: bool, wait_s: float = MAP_WAIT_S) -> None:
        """``wanted``: the agent fuses landmarks (use_landmarks)."""
        self.wanted = bool(wanted)
        self.wait_ns = int(round(wait_s * 1e9))
        self.arrived = False
        self.first_ns: int | None = None
        self.last_ns: int | None = None
        self.missing = False
        self._said = False

    def map_arrived(self) -> None:
        """The map came (a later one replaces it): nothing missing any more."""
        self.arrived = True
        self.missing = False

    @property
    def missing_s(self) -> float | None:
        """Input time without the map [s] once the wait is over; None otherwise."""
        if not self.missing or self.first_ns is None or self.last_ns is None:
            return None
        return (self.last_ns - self.first_ns) * 1e-9

    def check(self, t_ns: int) -> str | None:
        """An input at ``t_ns`` was processed: the warning text the first time it is due."""
        if not self.wanted or self.arrived:
            return None
        if self.first_ns is None or t_ns < self.first_ns:  # first input, or time went back
            self.first_ns = int(t_ns)
            self.missing = False  # waits again (said once all the same)
        self.last_ns = int(t_ns)
        if t_ns - self.first_ns < self.wait_ns:
            return None
        self.missing = True
        if self._said:
            return None
        self._said = True
        return (
            f'use_landmarks is set but no landmark map has arrived after '
            f'{(t_ns - self.first_ns) * 1e-9:.1f} s of input: landmark sightings are dropped '
            'as unknown targets (is /landmarks published, transient local, under the team '
            "namespace? a bag player with start_offset latches the bag's map)"
        )
