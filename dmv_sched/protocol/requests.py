"""The GetBelief request machine of one measurement step.

Owns, per teammate asked, the life of its belief request: sent once
(:meth:`BeliefRequests.send`), sent again when no answer came within ``resend_s``
(a lost request or response), asked again every ``retry_s`` while the teammate
answers ``not_ready``, allowed a prediction once ``wait_s`` have passed since the
first send, and given up at ``timeout_s`` after the first send; and the bytes the
exchanges cost (``payload_bytes``: answers that delivered a belief, as the offline
engine counts them; ``overhead_bytes``: resends, refusals, rejections, timeouts).
Every outcome goes to the ``deliver`` callback as (teammate, belief or None,
reason): the caller gives it to the :class:`~dmv_sched.core.agent.MeasurementStep`
and chooses the next best teammate. It must not touch the step, the estimator or
messages: the :class:`Transport` port sends and cancels, and the node converts
answers before :meth:`BeliefRequests.answered` sees them.

Times: wall seconds from the injected monotonic clock.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from typing import Any, Protocol

from dmv_sched.core.belief import Belief
from dmv_sched.protocol.answering import ResultCode
from dmv_sched.protocol.reorder import Clock

#: (teammate, belief or None, reason when None) -> None
Deliver = Callable[[int, Belief | None, str], None]


class Transport(Protocol):
    """How requests reach a teammate (the node: a GetBelief client per teammate)."""

    def send(self, j: int, stamp_ns: int, allow_prediction: bool) -> tuple[Any, int] | None:
        """Send a request to ``j``: (handle, request bytes), or None if ``j`` has no server."""
        ...

    def cancel(self, j: int, handle: Any) -> None:
        """Forget the request ``handle`` to ``j`` (its answer, if any, is ignored)."""
        ...

    def running(self, j: int) -> bool:
        """True if ``j``'s agent is known to run (discovered: its GetBelief server is there)."""
        ...


class BeliefRequests:
    """The requests of the step in progress (see the module docstring)."""

    def __init__(
        self,
        clock: Clock,
        transport: Transport,
        deliver: Deliver,
        counters: Counter,
        *,
        wait_s: float,
        resend_s: float,
        timeout_s: float,
        retry_s: float = 0.01,
    ) -> None:
        """Requests through ``transport``; outcomes to ``deliver``; events into ``counters``.

        Args:
            wait_s: after this long since the first send [s], a request allows a
                prediction (the teammate answers even if not ready).
            resend_s: a request unanswered this long [s] is sent again.
            timeout_s: a teammate not answered this long after the first send [s] is
                given up ('timeout').
            retry_s: delay of the next request after a ``not_ready`` answer [s].
        """
        self.clock = clock
        self.transport = transport
        self.deliver = deliver
        self.counters = counters
        self.wait_s = float(wait_s)
        self.resend_s = float(resend_s)
        self.timeout_s = float(timeout_s)
        self.retry_s = float(retry_s)
        self.stamp_ns = 0
        self.active = False
        self.payload_bytes = 0
        self.overhead_bytes = 0
        #: teammate -> (deadline [s], handle) of the request awaiting an answer
        self.pending: dict[int, tuple[float, Any]] = {}
        #: teammate -> when to ask again after not_ready [s]
        self.retry_at: dict[int, float] = {}
        self._first_sent: dict[int, float] = {}
        self._sent_at: dict[int, float] = {}
        self._req_bytes: dict[int, int] = {}

    # -- the step ------------------------------------------------------------------------
    def begin(self, stamp_ns: int) -> None:
        """A new step asks for beliefs at ``stamp_ns``; its byte counts start at 0."""
        self.stamp_ns = int(stamp_ns)
        self.active = True
        self.payload_bytes = self.overhead_bytes = 0

    def end(self) -> None:
        """The step is over."""
        self.active = False

    def clear(self) -> None:
        """Drop every request (time jumped back): cancel what is pending."""
        for j, (_, handle) in list(self.pending.items()):
            self.transport.cancel(j, handle)
        self.pending.clear()
        self.retry_at.clear()
        self.active = False

    # -- sending -------------------------------------------------------------------------
    def send(self, j: int) -> bool:
        """First request of this step to ``j``; False if ``j`` has no server (nothing sent)."""
        self._first_sent[j] = self.clock()
        return self._request(j)

    def _request(self, j: int) -> bool:
        now = self.clock()
        allow = now - self._first_sent[j] >= self.wait_s
        sent = self.transport.send(j, self.stamp_ns, allow)
        if sent is None:
            return False
        handle, nbytes = sent
        self._req_bytes[j] = nbytes
        self.pending[j] = (self._first_sent[j] + self.timeout_s, handle)
        self._sent_at[j] = now
        self.counters['belief_requests'] += 1
        return True

    # -- answers -------------------------------------------------------------------------
    def owns(self, j: int, handle: Any) -> bool:
        """True if ``handle`` is the request to ``j`` awaiting an answer (else: stale)."""
        return j in self.pending and self.pending[j][1] is handle

    def failed(self, j: int, handle: Any) -> None:
        """The request ``handle`` ended without an answer (cancelled, transport error)."""
        if not self.owns(j, handle):
            return
        del self.pending[j]
        self.deliver(j, None, 'failed')

    def answered(
        self,
        j: int,
        handle: Any,
        code: ResultCode,
        nbytes: int,
        belief: Belief | None = None,
        rejected: str = '',
    ) -> None:
        """An answer of ``nbytes`` to request ``handle``.

        ``code`` is :attr:`ResultCode.OK` with the converted ``belief``, or with
        ``rejected`` (the counter reason) when the belief failed validation; any other
        code is a refusal. A stale handle (timed out or resent already) is ignored.
        """
        if not self.owns(j, handle):
            return
        del self.pending[j]
        exchanged = self._req_bytes.get(j, 0) + int(nbytes)
        if code != ResultCode.OK:
            self.overhead_bytes += exchanged
            if code == ResultCode.NOT_READY and self.clock() < self._deadline(j):
                self.retry_at[j] = self.clock() + self.retry_s
                return
            self.counters[f'belief_refused_{code.key}'] += 1
            self.deliver(j, None, f'refused_{code.key}')
            return
        if belief is None:
            self.overhead_bytes += exchanged
            self.deliver(j, None, f'rejected_{rejected or "invalid"}')
            return
        self.payload_bytes += exchanged
        self.deliver(j, belief, '')

    def _deadline(self, j: int) -> float:
        return self._first_sent[j] + self.timeout_s

    # -- the clock -----------------------------------------------------------------------
    def check_timeouts(self, now: float) -> None:
        """Give up requests past their deadline; send again those unanswered for resend_s."""
        for j, (deadline, handle) in list(self.pending.items()):
            if now >= deadline:
                self.transport.cancel(j, handle)
                del self.pending[j]
                self.counters['belief_timeouts'] += 1
                self.overhead_bytes += self._req_bytes.get(j, 0)
                self.deliver(j, None, 'timeout')
            elif now - self._sent_at.get(j, now) >= self.resend_s:
                # no answer yet: the request or its response may be lost (a lossy link,
                # or a response sent before the reply path was discovered): ask again
                self.transport.cancel(j, handle)
                del self.pending[j]
                self.counters['belief_resends'] += 1
                self.overhead_bytes += self._req_bytes.get(j, 0)
                if not self._request(j):
                    self.deliver(j, None, 'unavailable')
        for j in list(self.retry_at):
            if now >= self._deadline(j):
                del self.retry_at[j]
                self.counters['belief_timeouts'] += 1
                self.deliver(j, None, 'timeout')

    def send_retries(self, now: float) -> None:
        """Ask again the teammates that answered not_ready, once their retry time came."""
        for j, when in list(self.retry_at.items()):
            if now >= when:
                del self.retry_at[j]
                if self.active:
                    self.counters['belief_retries'] += 1
                    if not self._request(j):
                        self.deliver(j, None, 'unavailable')
