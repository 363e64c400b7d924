"""Bounds on one request (time, grounding size, answers, rule-file size), and clingo calls that
keep them and stay interruptible.

clingo grounds and solves in C with Python's GIL released, so neither a time limit nor Ctrl-C
(SIGINT, which Python delivers to the main thread between bytecodes) reaches it. Hence:

- grounding runs in a worker thread (long-lived: one kept idle per concurrent caller, since
  starting a thread per call cost ~160 us of CPU on every mask step) while the calling thread
  waits in short slices; a ground
  program observer counts the ground rules (facts included) as clingo produces them and raises
  as soon as the count passes the bound, or the waiting thread asks it to stop (time limit,
  Ctrl-C). A stretch of grounding that produces no rule (a join whose every instance fails a
  comparison) cannot be stopped from inside: the waiting thread still returns within
  ``POLL_SECONDS`` of the deadline or of Ctrl-C, and the worker ends on its own later
  (:func:`busy_workers`; the CLI exits the process instead of waiting for it);
- solving runs asynchronously and is waited for in short slices, then cancelled.
"""

from __future__ import annotations

import atexit
import math
import os
import queue
import sys
import threading
import time
from contextlib import contextmanager
from contextvars import Context, ContextVar
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable, Iterator

import clingo

from engine.diagnostics import LimitExceeded, RequestError

DEFAULT_TIME_LIMIT = 300.0  # seconds per request (Pareto modes: per agent, anytime)
MAX_TIME_LIMIT = 7 * 24 * 3600.0  # a week: beyond it, a typo (1e10, inf) rather than a wish
DEFAULT_MAX_GROUND_RULES = 2_000_000  # about 1 GB of clingo memory at most
DEFAULT_MAX_ANSWERS = 10_000  # enumerated CASs per agent (mode cas); more: complete = False
DEFAULT_MAX_FILE_BYTES = 1_000_000  # a rule file (the parser takes ~16 s and ~300 MB per MB)
POLL_SECONDS = 0.05  # how often a waiting thread looks at the clock and at Ctrl-C


@dataclass(frozen=True)
class Limits:
    """The bounds of a request; ``None`` switches one off. Validated on construction."""

    time_limit: float | None = DEFAULT_TIME_LIMIT
    max_ground_rules: int | None = DEFAULT_MAX_GROUND_RULES
    max_answers: int | None = DEFAULT_MAX_ANSWERS
    max_file_bytes: int | None = DEFAULT_MAX_FILE_BYTES

    def __post_init__(self) -> None:
        check_time_limit(self.time_limit)
        for name in ("max_ground_rules", "max_answers", "max_file_bytes"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
                raise RequestError(f"{name} must be a positive integer or None, got {value!r}")

    def with_time_limit(self, seconds: float | None) -> "Limits":
        """These limits with another time limit (``None``: keep this one)."""
        return self if seconds is None else replace(self, time_limit=seconds)


def check_time_limit(seconds: Any) -> None:
    """A time limit is None or a positive, finite number of seconds up to a week."""
    if seconds is None:
        return
    if isinstance(seconds, bool) or not isinstance(seconds, (int, float)) or not math.isfinite(seconds) \
            or not 0 < seconds <= MAX_TIME_LIMIT:
        raise RequestError(f"time limit must be a positive number of seconds up to {MAX_TIME_LIMIT:g} "
                           f"(a week), got {seconds!r}")


class Budget:
    """The clock and the grounding count of one request."""

    def __init__(self, limits: Limits) -> None:
        self.limits = limits
        self.deadline = None if limits.time_limit is None else time.monotonic() + limits.time_limit
        self.ground_rules = 0

    def remaining(self) -> float | None:
        return None if self.deadline is None else self.deadline - time.monotonic()

    def expired(self) -> bool:
        return self.deadline is not None and time.monotonic() >= self.deadline

    def check(self, doing: str) -> None:
        if self.expired():
            raise LimitExceeded(f"time limit of {self.limits.time_limit:g} s reached while {doing}",
                                bound="time_limit", limit=self.limits.time_limit)


# ---------------------------------------------------------------- grounding


class _Stop(Exception):
    """Raised inside clingo's grounding (from the observer) to end it."""


class _Counter(clingo.Observer):
    """Counts ground rules as clingo emits them; raises once past the bound or when told to stop."""

    def __init__(self, budget: Budget) -> None:
        self.budget = budget
        self.cap = budget.limits.max_ground_rules
        self.stop = False

    def rule(self, choice: bool, head: Any, body: Any) -> None:
        self._count()

    def weight_rule(self, choice: bool, head: Any, lower_bound: int, body: Any) -> None:
        self._count()

    def _count(self) -> None:
        self.budget.ground_rules += 1
        if self.stop or (self.cap is not None and self.budget.ground_rules > self.cap):
            raise _Stop

    def register(self, control: clingo.Control) -> None:
        """Observe ``control``'s grounding. Through clingo's C API where the wrapper exposes it:
        clingo's Python observer builds two lists per ground rule, which doubled the grounding
        time of a small request (about 2 us per rule); a bare callback costs a fraction of that."""
        mem = getattr(control, "_mem", None)  # where clingo's wrapper keeps its callbacks alive
        if _lib is None or mem is None:
            control.register_observer(self)
            return
        budget, cap = self.budget, self.cap

        def counted(*_: Any) -> bool:  # False: clingo stops grounding with a RuntimeError
            budget.ground_rules += 1
            return not (self.stop or (cap is not None and budget.ground_rules > cap))

        callbacks = [_ffi.callback(_RULE, counted, error=False),
                     _ffi.callback(_WEIGHT_RULE, counted, error=False)]
        mem.extend(callbacks)  # alive as long as the control (the struct holds bare pointers)
        observer = _ffi.new("clingo_ground_program_observer_t*")  # clingo copies the struct
        observer.rule, observer.weight_rule = callbacks
        if not _lib.clingo_control_register_observer(control._rep, observer, False, _ffi.NULL):
            raise RuntimeError(f"clingo: {_ffi.string(_lib.clingo_error_message()).decode()}")


try:  # clingo's cffi layer, for the cheap observer above
    from clingo._internal import _ffi, _lib
except ImportError:  # pragma: no cover - another clingo build: the Python observer still works
    _ffi = _lib = None
_RULE = "bool(bool, clingo_atom_t const *, size_t, clingo_literal_t const *, size_t, void *)"
_WEIGHT_RULE = ("bool(bool, clingo_atom_t const *, size_t, clingo_weight_t, "
                "clingo_weighted_literal_t const *, size_t, void *)")


# Grounding threads given up on, by their "finished" events. (Their Thread objects cannot be
# asked: a Thread.join() interrupted by Ctrl-C can leave is_alive() False for a running thread.)
_ABANDONED: list[threading.Event] = []


def busy_workers() -> int:
    """Grounding threads given up on (time limit, Ctrl-C) that are still inside clingo."""
    return sum(1 for finished in _ABANDONED if not finished.is_set())


def ground(control: clingo.Control, parts: list[tuple[str, list]], budget: Budget,
           context: Any = None, *, counter: "_Counter | None" = None) -> "_Counter":
    """``control.ground(parts, context)`` within the budget's time and rule count; Ctrl-C in the
    calling thread stops it within ``POLL_SECONDS`` (KeyboardInterrupt). Without a bound on
    ground rules no observer counts them (counting costs about a third of a small grounding):
    the calling thread still returns at the deadline or on Ctrl-C, and the grounding then ends
    on its own (:func:`busy_workers`). Returns the rule counter; ``counter``: the one an earlier
    step of this control returned (still registered, it counts this step too, and stopping it
    stops this step)."""
    if counter is None:
        counter = _Counter(budget)
        if counter.cap is not None:
            counter.register(control)
    failure: list[BaseException] = []
    finished = threading.Event()

    def work() -> None:
        try:
            control.ground(parts, context=context)
        except BaseException as err:  # noqa: BLE001 - handed to the waiting thread
            failure.append(err)

    _worker().run(work, finished)
    try:
        while not finished.wait(POLL_SECONDS):
            if budget.expired():
                _give_up(finished, counter, 3)
                budget.check("grounding")
    except KeyboardInterrupt:
        _give_up(finished, counter, 130)
        raise
    if failure:
        _raise_ground_failure(failure[0], budget, counter)
    return counter


class _Worker:
    """A daemon thread that runs grounding jobs one after the other. It is idle (in ``_IDLE``)
    from the moment a job has ended until :func:`_worker` hands it the next, so a worker given
    up on (time limit, Ctrl-C) is not reused while it is still inside clingo."""

    def __init__(self) -> None:
        self._jobs: queue.SimpleQueue[tuple[Callable[[], None], threading.Event]] = queue.SimpleQueue()
        self.thread = threading.Thread(target=self._serve, name="guardian-ground", daemon=True)
        self.thread.start()

    def run(self, job: Callable[[], None], finished: threading.Event) -> None:
        """Run ``job`` (which must not raise) in this worker, then set ``finished``."""
        self._jobs.put((job, finished))

    def _serve(self) -> None:
        while True:
            job, finished = self._jobs.get()
            try:
                Context().run(job)  # what a new thread had: no context variables of an earlier job
            finally:
                # idle before the caller is woken, so that its next grounding finds this worker
                with _IDLE_LOCK:
                    _IDLE.append(self)
                finished.set()
            del job, finished  # an idle worker must not keep the last job's control alive


_IDLE: list[_Worker] = []
_IDLE_LOCK = threading.Lock()


def _worker() -> _Worker:
    """An idle grounding worker, or a new one when every worker is busy (another thread
    grounds, or a grounding given up on still runs)."""
    with _IDLE_LOCK:
        if _IDLE:
            return _IDLE.pop()
    return _Worker()


def _forget_workers() -> None:
    """In a forked child the workers' threads do not exist: a job handed to one would wait forever."""
    global _IDLE_LOCK
    _IDLE_LOCK = threading.Lock()  # the parent may have held it while forking
    _IDLE.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_workers)


def _give_up(finished: threading.Event, counter: _Counter, exit_code: int) -> None:
    """Ask the grounding to stop; wait for it briefly, else leave it to end on its own."""
    counter.stop = True
    if not finished.wait(POLL_SECONDS):
        _ABANDONED[:] = [e for e in _ABANDONED if not e.is_set()] + [finished]
        _EXIT_CODE[0] = exit_code


_EXIT_CODE = [1]


@atexit.register
def _exit_past_busy_workers() -> None:
    """Python's shutdown would free clingo's memory under a grounding thread still running in
    it (a crash): a process that ends while one is busy ends here, with the code of the reason
    it was given up (3: time limit, 130: Ctrl-C)."""
    if busy_workers():
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_EXIT_CODE[0])


def _raise_ground_failure(err: BaseException, budget: Budget, counter: _Counter) -> None:
    cap = budget.limits.max_ground_rules
    past_cap = counter.cap is not None and budget.ground_rules > counter.cap
    if isinstance(err, _Stop) or (isinstance(err, RuntimeError) and (counter.stop or past_cap)):
        if counter.stop:
            budget.check("grounding")
        raise LimitExceeded(f"grounding exceeded {cap:,} ground rules: the rules join too many facts "
                            "(raise --max-ground-rules if this is intended)",
                            bound="max_ground_rules", limit=cap) from None
    if isinstance(err, MemoryError):
        raise LimitExceeded("grounding ran out of memory (lower --max-ground-rules to stop earlier)",
                            bound="memory", limit=None) from None
    raise err


# ---------------------------------------------------------------- solving


def models(control: clingo.Control, budget: Budget, doing: str = "solving") -> Iterator[clingo.Model]:
    """The models of ``control.solve()``, waited for in slices so that the time limit and Ctrl-C
    end the search (the search is cancelled when the iterator is closed or raises)."""
    with control.solve(yield_=True, async_=True) as handle:
        while True:
            handle.resume()
            while not handle.wait(POLL_SECONDS):
                budget.check(doing)
            budget.check(doing)  # models may come faster than a slice: look at the clock each time
            model = handle.model()
            if model is None:
                return
            yield model


def each_model(control: clingo.Control, budget: Budget, doing: str, take: Callable[[clingo.Model], bool]) -> None:
    """Hand every model to ``take`` (False from it stops the search) in clingo's solving thread,
    while this thread waits in slices for the time limit and Ctrl-C (leaving the block cancels
    the search). Resuming an asynchronous search model by model (:func:`models`) costs two
    thread switches per model, more than the search itself when models are many and cheap."""
    failure: list[BaseException] = []

    def guarded(model: clingo.Model) -> bool:
        try:
            return bool(take(model))
        except BaseException as err:  # noqa: BLE001 - raised again in the calling thread
            failure.append(err)
            return False

    budget.check(doing)
    with control.solve(on_model=guarded, async_=True) as handle:
        while not handle.wait(POLL_SECONDS):
            budget.check(doing)
        handle.get()
    budget.check(doing)  # a search shorter than one poll slice is bound by the limit too
    if failure:
        raise failure[0]


def wait_solved(handle: clingo.SolveHandle, deadline: float | None) -> bool:
    """Wait for an asynchronous solve until ``deadline`` (monotonic seconds; None: no deadline)
    in slices, so that a huge or infinite time limit waits rather than failing at once and
    Ctrl-C gets through; True when the search finished."""
    while True:
        remaining = None if deadline is None else deadline - time.monotonic()
        if remaining is not None and remaining <= 0:
            return handle.wait(0)
        if handle.wait(POLL_SECONDS if remaining is None else min(POLL_SECONDS, remaining)):
            return True


# ---------------------------------------------------------------- rule-file size

# The bound of the load in progress (engine.program.load sets it; the parser checks every rule
# file and include against it before reading).
_MAX_FILE_BYTES: ContextVar[int | None] = ContextVar("guardian_max_file_bytes", default=DEFAULT_MAX_FILE_BYTES)


@contextmanager
def file_bound(max_bytes: int | None) -> Iterator[None]:
    """Rule files read in this block are refused above ``max_bytes`` (None: no bound)."""
    token = _MAX_FILE_BYTES.set(max_bytes)
    try:
        yield
    finally:
        _MAX_FILE_BYTES.reset(token)


def check_rule_file_size(path: Path) -> None:
    """Refuse a rule file over the bound before reading it (the parser needs ~16 s per MB)."""
    try:
        size = path.stat().st_size
    except (OSError, ValueError):
        return  # the reader says why it cannot be read
    _check_size(str(path), size)


def check_rule_text_size(text: str) -> None:
    _check_size("the norm text", len(text.encode("utf-8", "surrogatepass")))


def _check_size(what: str, size: int) -> None:
    cap = _MAX_FILE_BYTES.get()
    if cap is not None and size > cap:
        raise LimitExceeded(f"{what}: {size:,} bytes is more than the rule-file bound of {cap:,} bytes "
                            "(raise --max-file-bytes to read it)", bound="max_file_bytes", limit=cap)
