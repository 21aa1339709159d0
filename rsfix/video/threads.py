"""Overlap decoding and encoding with compute: a prefetching iterator and a write-behind wrapper.

Both run one daemon thread fed through a bounded queue, so memory stays at ``depth``
items. Errors raised in the thread are re-raised, unchanged (same exception object), in
the caller's thread: by the next ``next()`` for :func:`prefetch`, by the next
``write()``/``close()`` for :class:`BackgroundWriter`. On an exception in the caller,
including ``KeyboardInterrupt``, closing the generator / aborting the writer stops the
thread and joins it. Decoders and encoders release the GIL, so the overlap is real.
"""

from __future__ import annotations

import queue
import threading
from typing import Any, Generator, Generic, Iterable, Protocol, TypeVar

T = TypeVar("T")
T_contra = TypeVar("T_contra", contravariant=True)

_POLL_S = 0.1  # how often a blocked thread re-checks the stop flag


class _End:
    """Queue sentinel: the producer finished; ``error`` is its exception or None."""

    def __init__(self, error: BaseException | None = None) -> None:
        self.error = error


def _put(q: "queue.Queue[Any]", item: Any, stop: threading.Event) -> bool:
    """Put ``item`` unless ``stop`` gets set first; returns whether it was queued."""
    while not stop.is_set():
        try:
            q.put(item, timeout=_POLL_S)
            return True
        except queue.Full:
            continue
    return False


def _produce(iterable: Iterable[T], q: "queue.Queue[Any]", stop: threading.Event) -> None:
    """Thread body of :func:`prefetch`: iterate, queue items, then queue the end marker."""
    iterator = iter(iterable)
    error: BaseException | None = None
    try:
        for item in iterator:
            if not _put(q, item, stop):
                break
    except BaseException as exc:  # noqa: BLE001 -- handed to the consumer, re-raised there
        error = exc
    finally:
        # Close the source in the thread that ran it (generators cannot be closed elsewhere
        # while running) so its own cleanup (e.g. closing a container) runs now.
        close = getattr(iterator, "close", None)
        if close is not None:
            try:
                close()
            except Exception as exc:  # noqa: BLE001 -- surfaced to the consumer below
                error = error or exc
        _put(q, _End(error), stop)


def prefetch(iterable: Iterable[T], depth: int = 4) -> Generator[T, None, None]:
    """Yield the items of ``iterable``, produced up to ``depth`` ahead in a background thread.

    The producer's exception is re-raised here after the items produced before it. Closing
    the returned generator (``break``, an exception or Ctrl-C in the consumer, garbage
    collection) stops and joins the producer thread. ``depth`` >= 1.
    """
    if depth < 1:
        raise ValueError(f"prefetch depth must be >= 1, got {depth}")
    q: "queue.Queue[Any]" = queue.Queue(maxsize=depth)
    stop = threading.Event()
    thread = threading.Thread(target=_produce, args=(iterable, q, stop), name="rsfix-prefetch", daemon=True)
    thread.start()
    try:
        while True:
            item = q.get()
            if isinstance(item, _End):
                if item.error is not None:
                    raise item.error
                return
            yield item
    finally:
        stop.set()
        # Unblock a producer waiting on a full queue, then wait for it to finish.
        while thread.is_alive():
            try:
                q.get(timeout=_POLL_S)
            except queue.Empty:
                pass
        thread.join()


class Writer(Protocol[T_contra]):
    """Anything with ``write(item)`` and ``close()``; ``abort()`` is used when present."""

    def write(self, item: T_contra) -> None: ...

    def close(self) -> None: ...


class CloseOrAbort:
    """Context-manager mixin for writers: ``close()`` on success, ``abort()`` on any exception
    (Ctrl-C included), so a failed ``with`` block leaves no output under the final name."""

    def close(self) -> None:
        raise NotImplementedError

    def abort(self) -> None:
        raise NotImplementedError

    def __enter__(self: "W") -> "W":
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *rest: object) -> None:
        if exc_type is None:
            try:
                self.close()
            except BaseException:
                self.abort()  # a close() cut short (an error, Ctrl-C) leaves nothing either
                raise
        else:
            self.abort()


W = TypeVar("W", bound=CloseOrAbort)


class BackgroundWriter(CloseOrAbort, Generic[T]):
    """Run ``writer.write`` in a background thread behind a queue of ``depth`` items.

    ``write(item)`` returns as soon as the item is queued (it blocks while the queue is
    full). The item is handed over: do not modify an array after writing it. The first
    error of the wrapped writer is raised by the next ``write()`` or by ``close()``; after
    it, nothing more is written. ``close()`` waits for the queue to drain, then closes the
    wrapped writer; ``abort()`` drops what is queued and calls ``writer.abort()`` (or
    ``close()`` if it has none). As a context manager it closes on success and aborts on
    any exception (Ctrl-C included).
    """

    def __init__(self, writer: Writer[T], depth: int = 4) -> None:
        if depth < 1:
            raise ValueError(f"BackgroundWriter depth must be >= 1, got {depth}")
        self.writer = writer
        self._queue: "queue.Queue[Any]" = queue.Queue(maxsize=depth)
        self._stop = threading.Event()
        self._error: BaseException | None = None
        self._done = False  # close() or abort() was called
        self._settled = False  # the wrapped writer was closed or aborted
        self._thread = threading.Thread(target=self._run, name="rsfix-writer", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                item = self._queue.get(timeout=_POLL_S)
            except queue.Empty:
                continue
            if isinstance(item, _End):
                return
            if self._error is not None:
                continue  # keep draining so write() never blocks forever after an error
            try:
                self.writer.write(item)
            except BaseException as exc:  # noqa: BLE001 -- re-raised in the caller's thread
                self._error = exc

    def _raise_pending(self) -> None:
        if self._error is not None:
            raise self._error

    def write(self, item: T) -> None:
        """Queue ``item`` for writing; raises the wrapped writer's earlier error, if any."""
        if self._done:
            raise ValueError("write() on a closed BackgroundWriter")
        self._raise_pending()
        if not _put(self._queue, item, self._stop) or not self._thread.is_alive():
            raise RuntimeError("the background writer thread has stopped")

    def close(self) -> None:
        """Write everything queued, stop the thread, close the wrapped writer.

        If a write failed, the wrapped writer is aborted instead and the error is raised.
        """
        if self._done:
            return
        self._done = True
        _put(self._queue, _End(), self._stop)
        self._thread.join()
        if self._error is not None:
            self._abort_writer()
            raise self._error
        self._settled = True
        self.writer.close()

    def abort(self) -> None:
        """Drop queued items, stop the thread, abort the wrapped writer (idempotent). Also after
        a close() that an interrupt cut short while it waited for the queue to drain."""
        if self._settled:
            return
        self._done = True
        self._stop.set()
        self._thread.join()
        self._abort_writer()

    def _abort_writer(self) -> None:
        self._settled = True
        abort = getattr(self.writer, "abort", None)
        (abort or self.writer.close)()
