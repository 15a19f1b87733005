"""The run log's writer thread: the logging calls of a command's loop only queue what they log.

:class:`LogWriter` owns a bounded queue and one daemon thread. A logging call on the caller's thread
snapshots its values (copies of the arrays) and appends one item to the queue (a deque append: no
lock, no wake-up); the writer thread drains the queue every ``poll_s`` (default 10 ms), serialises
each item (protobuf for MCAP, Arrow columns for rerun) and writes it, and flushes both files every
``flush_interval_s`` (default 0.5 s, on a fixed cadence), so a ``kill -9`` loses what was logged in
the last half second plus what the writer had not yet drained.

Drop policy: the queue holds at most ``max_items`` items and ``max_bytes`` bytes of image data; a
logging call that finds it full drops its own item (the newest; what is queued is kept, the caller
never waits) and counts it per path. The counts are in ``run.json`` under ``runlog.dropped``; at
100 Hz the default bound (20,000 items, 256 MiB) is tens of seconds of backlog, so drops mean the
machine could not keep up with the logging for that long.

A write that fails (disk full, file-size limit, quota) stops the writer: nothing more is written,
:attr:`LogWriter.error` holds a :class:`mimic.errors.WriteFailedError` naming the file, and the
owner raises it at the next logging call and marks the run ``failed``. No call waits on a failed
writer: :meth:`LogWriter.stop` joins the thread with a timeout.
"""

from __future__ import annotations

import collections
import threading
import time
from collections.abc import Callable
from typing import Any

from mimic.errors import WriteFailedError

#: one queued logging call: (kind, path, (frame, sim_time, wall_ns), payload, image bytes)
Item = tuple[str, str, tuple[int | None, float | None, int], Any, int]


class LogWriter:
    """A bounded queue of logging calls and the thread that applies them (see the module doc).

    ``apply(item)`` serialises and writes one item; ``flush()`` makes everything applied so far
    durable in the files; ``finish()`` (called once, on the thread, at :meth:`stop`) closes them;
    ``abort()`` (after a failure, on the thread) closes what still can be, without waiting.
    Each may raise :class:`WriteFailedError` (or any exception, kept as :attr:`error`).
    """

    def __init__(
        self,
        apply: Callable[[Item], None],
        flush: Callable[[], None],
        finish: Callable[[], None],
        abort: Callable[[], None] | None = None,
        *,
        flush_interval_s: float = 0.5,
        poll_s: float = 0.01,
        max_items: int = 20_000,
        max_bytes: int = 256 << 20,
    ) -> None:
        self._apply, self._flush, self._finish, self._abort = apply, flush, finish, abort
        self._interval, self._poll = flush_interval_s, poll_s
        self._max_items, self._max_bytes = max_items, max_bytes
        self._queue: collections.deque[Item] = collections.deque()
        self._queued_bytes = 0
        self._bytes_lock = threading.Lock()
        self.dropped: dict[str, int] = {}
        self.rejected: dict[str, str] = {}  # path -> why an item could not be serialised (first one)
        self.error: BaseException | None = None
        self.flushes = 0
        self.last_flush_s = 0.0
        self.max_flush_gap_s = 0.0
        self._flush_done = threading.Condition()
        self._flush_wanted = threading.Event()
        self._stopping = threading.Event()
        self.stopping = False  # = self._stopping.is_set(), read by RunLog's inline append
        self.queue, self.max_items = self._queue, max_items
        self._thread = threading.Thread(target=self._run, name="mimic-runlog-writer", daemon=True)
        self._thread.start()

    # ----------------------------------------------------------------------------- caller's side
    def put(self, item: Item, *, always: bool = False) -> bool:
        """Queue ``item``; ``False`` (and a count in :attr:`dropped`) when the queue is full or the writer
        stopped. ``always``: past the bound (a blueprint, sent once)."""
        nbytes = item[4]
        if (
            self.error is not None
            or self._stopping.is_set()
            or (not always and len(self._queue) >= self._max_items)
            or (not always and nbytes and self._queued_bytes + nbytes > self._max_bytes)
        ):
            if self.error is None:
                self.dropped[item[1]] = self.dropped.get(item[1], 0) + 1
            return False
        if nbytes:
            with self._bytes_lock:
                self._queued_bytes += nbytes
        self._queue.append(item)
        return True

    def flush(self, timeout_s: float = 30.0) -> bool:
        """Ask the thread for a flush now and wait for it (at most ``timeout_s``); ``False`` if it did not come."""
        if self.error is not None or not self._thread.is_alive():
            return False
        with self._flush_done:
            target = self.flushes + 1
            self._flush_wanted.set()
            return (
                self._flush_done.wait_for(
                    lambda: self.flushes >= target or self.error is not None or not self._thread.is_alive(),
                    timeout=timeout_s,
                )
                and self.error is None
            )

    def stop(self, timeout_s: float = 60.0) -> bool:
        """Drain the queue, flush, ``finish()``; wait at most ``timeout_s``. ``False`` if the thread is still busy."""
        self.stopping = True
        self._stopping.set()
        self._thread.join(timeout=timeout_s)
        return not self._thread.is_alive()

    @property
    def pending(self) -> int:
        """Items queued and not yet applied."""
        return len(self._queue)

    # ----------------------------------------------------------------------------- the thread
    def _run(self) -> None:
        next_flush = time.monotonic() + self._interval
        last_flush = time.monotonic()
        try:
            while True:
                stopping = self._stopping.is_set()
                wait = min(self._poll, max(next_flush - time.monotonic(), 0.0))
                if not stopping:
                    self._flush_wanted.wait(wait)
                self._drain()
                now = time.monotonic()
                if stopping or now >= next_flush or self._flush_wanted.is_set():
                    self._flush_wanted.clear()
                    self._drain()
                    self._timed_flush()
                    self.max_flush_gap_s = max(self.max_flush_gap_s, time.monotonic() - last_flush)
                    last_flush = time.monotonic()
                    # a fixed cadence: a slow flush does not push the next one back
                    next_flush = max(next_flush + self._interval, now)
                if stopping:
                    break
            self._finish()
        except BaseException as e:  # kept for the owner: a writer never raises into the void
            self.error = e
            self._queue.clear()
            if self._abort is not None:
                self._abort()
        finally:
            with self._flush_done:
                self._flush_done.notify_all()

    def _timed_flush(self) -> None:
        t0 = time.monotonic()
        self._flush()
        self.last_flush_s = time.monotonic() - t0
        with self._flush_done:
            self.flushes += 1
            self._flush_done.notify_all()

    def _drain(self) -> None:
        queue, apply = self._queue, self._apply
        while queue:
            item = queue.popleft()
            if item[4]:
                with self._bytes_lock:
                    self._queued_bytes -= item[4]
            try:
                apply(item)
                # hand the GIL to a waiting logging thread now, not after the interpreter's switch
                # interval (5 ms): the loop that logs never waits longer than one item's serialising
                time.sleep(0)
            except WriteFailedError:
                raise
            except OSError as e:  # a file write: the owner turns it into a WriteFailedError
                raise WriteFailedError.from_os_error(e) from e
            except (ValueError, TypeError) as e:  # an item that cannot be serialised: skip it, say so
                self.dropped[item[1]] = self.dropped.get(item[1], 0) + 1
                self.rejected.setdefault(item[1], f"{type(e).__name__}: {e}")
