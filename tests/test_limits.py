"""Bounds on every request (time, ground rules, enumerated answers, rule-file size) and Ctrl-C.

Every bound is tested with a small value, so nothing here waits for a real exhaustion; the
Ctrl-C tests send a real SIGINT to a real ``python -m engine`` process."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import engine
from engine import GuardianError, LimitExceeded, Limits, RequestError
from engine.cli import main
from engine.limits import MAX_TIME_LIMIT

PYTHON = sys.executable
TRIPLE = "define t(X, Y, Z) when p(X), p(Y), p(Z).\naction a(X) for t(X, _, _).\n"
# A join whose instances all fail a comparison: clingo grounds it without emitting any rule.
QUIET = "define q when p(X), p(Y), p(Z), X + Y + Z < 0.\naction a(X) for p(X), q.\n"
PAIRS = "action a(X, Y) for p(X), n(Y).\n"  # every subset of the n(Y) is a CAS


def _facts(name: str, count: int) -> dict:
    return {name: [[i] for i in range(count)]}


def _pairs_state(count: int) -> dict:
    return {"p": [["x"]], "n": [[i] for i in range(count)]}


def _write(tmp_path: Path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_limit_exceeded_is_an_engine_error():
    assert issubclass(LimitExceeded, GuardianError) and issubclass(LimitExceeded, engine.SolveLimitError)
    assert engine.Limits is Limits


@pytest.mark.parametrize("field, value", [
    ("time_limit", float("inf")), ("time_limit", float("nan")), ("time_limit", 1e10), ("time_limit", 0),
    ("time_limit", -1), ("time_limit", "5"), ("time_limit", True), ("max_ground_rules", 0),
    ("max_answers", -3), ("max_answers", 2.5), ("max_file_bytes", False),
])
def test_a_bound_that_is_no_positive_sane_number_is_refused(field, value):
    with pytest.raises(RequestError, match=field.replace("_", " ") if field == "time_limit" else field):
        Limits(**{field: value})


@pytest.mark.parametrize("value", ["inf", "1e10", "nan", "0", "-2", "soon"])
def test_cli_refuses_a_time_limit_that_is_no_sane_number(value, capsys):
    with pytest.raises(SystemExit) as caught:
        main(["solve", "x.norms", "--state", "x.lp", "--time-limit", value])
    assert caught.value.code == 2 and "a week" in capsys.readouterr().err


def test_poss_with_the_largest_time_limit_waits_for_the_answer():
    """On main, a huge limit (1e10) made clingo's wait() return at once: "INFEASIBLE: time limit
    reached". Limits above a week are refused now, and a week waits like no limit."""
    program = engine.load("action a(x, K) for k(K).\n"
                          "objective o1: maximize sum { K : done a(x, K) }.\n"
                          "constraint one: never do a(x, K), do a(x, L), K != L.\n")
    state = {"k": [[1], [2], [3]]}
    answer = program.solve(state, mode="poss", time_limit=MAX_TIME_LIMIT)["x"]
    assert answer.feasible and answer.poss["optimal"] and answer.poss["cas"] == ["a(x,3)"]
    front = program.solve(state, mode="front", time_limit=MAX_TIME_LIMIT)["x"]
    assert front.complete and len(front.front) == 1
    with pytest.raises(RequestError):
        program.solve(state, mode="poss", time_limit=1e10)


def test_grounding_past_the_rule_bound_stops_with_limit_exceeded():
    program = engine.load(TRIPLE)
    with pytest.raises(LimitExceeded) as caught:
        program.solve(_facts("p", 40), limits=Limits(max_ground_rules=5_000))
    assert caught.value.bound == "max_ground_rules" and caught.value.limit == 5_000
    # the same request within the bound is answered
    assert program.solve(_facts("p", 3), mode="lss", limits=Limits(max_ground_rules=5_000))["0"].feasible


@pytest.mark.parametrize("mode", ["lss", "cas", "full", "check", "poss"])
def test_every_mode_keeps_the_rule_bound(mode, tmp_path, capsys):
    rules = _write(tmp_path, "t.norms", TRIPLE + "objective o: maximize sum { 1 : done a(X) }.\n")
    state = _write(tmp_path, "s.json", json.dumps(_facts("p", 40)))
    status = _write(tmp_path, "set.json", json.dumps(["Do a(0)", "P a(0)"]))
    args = ["solve", rules, "--state", state, "--mode", mode, "--max-ground-rules", "5000", "--format", "json",
            "--agent", "0", "--status-set", status]
    assert main(args) == 3
    out = capsys.readouterr()
    assert json.loads(out.out) == {"error": "limit", "bound": "max_ground_rules", "limit": 5000,
                                   "message": json.loads(out.out)["message"]}
    assert "limit reached: grounding exceeded 5,000 ground rules" in out.err


def test_which_cas_keeps_the_rule_bound():
    with pytest.raises(LimitExceeded):
        engine.load(TRIPLE).which_cas(_facts("p", 40), limits=Limits(max_ground_rules=5_000))


def test_cas_enumeration_stops_at_the_answer_cap_and_says_so():
    """On main the default cas mode enumerated all 2^n CASs (2^40: until memory ran out)."""
    program = engine.load(PAIRS)
    capped = program.solve(_pairs_state(12), limits=Limits(max_answers=100))["x"]
    assert capped.feasible and not capped.complete and len(capped.cas) == 100
    whole = program.solve(_pairs_state(6), limits=Limits(max_answers=100))["x"]
    assert whole.complete and len(whole.cas) == 64
    lss = program.solve(_pairs_state(12), mode="lss", limits=Limits(max_answers=100))["x"]
    assert lss.feasible and lss.complete and lss.lss == []


def test_the_default_cap_applies_without_options(tmp_path, capsys):
    rules = _write(tmp_path, "pairs.norms", PAIRS)
    state = _write(tmp_path, "s.json", json.dumps(_pairs_state(40)))
    assert main(["solve", rules, "--state", state, "--format", "json", "--max-answers", "50"]) == 0
    answer = json.loads(capsys.readouterr().out)["agents"]["x"]
    assert answer["complete"] is False and len(answer["cas"]) == 50


def test_an_enumeration_past_the_time_limit_is_stopped():
    with pytest.raises(LimitExceeded) as caught:
        engine.load(PAIRS).solve(_pairs_state(40), limits=Limits(time_limit=0.2, max_answers=None))
    assert caught.value.bound == "time_limit"


def test_rule_files_over_the_size_bound_are_refused_unread(tmp_path, capsys):
    big = _write(tmp_path, "big.norms", "action a(X) for p(X).\n" + "# padding\n" * 200)
    assert main(["norms", "check", big, "--max-file-bytes", "1000"]) == 3
    assert "more than the rule-file bound of 1,000 bytes" in capsys.readouterr().err
    assert main(["norms", "check", big]) == 0
    with pytest.raises(LimitExceeded, match="rule-file bound"):
        engine.load("action a(X) for p(X).\n" * 10, limits=Limits(max_file_bytes=100))
    top = _write(tmp_path, "top.norms", 'include "big.norms".\n')
    with pytest.raises(LimitExceeded, match="big.norms"):
        engine.load(Path(top), limits=Limits(max_file_bytes=1000))


# ---------------------------------------------------------------- Ctrl-C, in a real process


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / 100  # utime + stime in clock ticks (USER_HZ)


def _as_from_a_shell() -> None:
    """In the child before exec: SIGINT at its default and not blocked, as a terminal starts a
    command. A child inherits an ignored or blocked SIGINT from the test process, and in one full
    run (not reproduced alone) all three interrupt tests timed out as if something earlier in the
    session had left SIGINT ignored or blocked; the product's own handling is what is tested."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def _interrupt_while_busy(tmp_path: Path, rules: str, state: dict, *options: str) -> subprocess.CompletedProcess:
    """Start ``python -m engine solve``, wait until it has done a few CPU seconds of work (past
    start-up, into grounding or solving), send SIGINT, collect what it left."""
    args = [PYTHON, "-m", "engine", "solve", _write(tmp_path, "r.norms", rules),
            "--state", _write(tmp_path, "s.json", json.dumps(state)), *options]
    process = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               preexec_fn=_as_from_a_shell)
    try:
        while process.poll() is None and _cpu_seconds(process.pid) < 4.0:
            time.sleep(0.05)
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=60)
    finally:
        process.kill()
    return subprocess.CompletedProcess(args, process.returncode, out, err)


needs_proc = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads CPU time from /proc")


@needs_proc
@pytest.mark.parametrize("rules, count", [(TRIPLE, 1000), (QUIET, 1000)], ids=["grounding", "quiet-grounding"])
def test_ctrl_c_while_grounding_exits_130_without_a_traceback(tmp_path, rules, count):
    """On main, SIGINT was ignored while clingo grounded (the triple define ran to MemoryError)."""
    done = _interrupt_while_busy(tmp_path, rules, _facts("p", count), "--max-ground-rules", "1000000000")
    assert (done.returncode, done.stderr) == (130, "guardian: interrupted\n"), done.stderr[-2000:]


@needs_proc
def test_ctrl_c_while_solving_exits_130_without_a_traceback(tmp_path):
    done = _interrupt_while_busy(tmp_path, PAIRS, _pairs_state(40), "--max-answers", "1000000000")
    assert (done.returncode, done.stderr) == (130, "guardian: interrupted\n"), done.stderr[-2000:]


def test_a_time_limit_reached_in_a_quiet_grounding_exits_3(tmp_path):
    """The grounding cannot be stopped from inside (it emits nothing): the process still answers."""
    args = [PYTHON, "-m", "engine", "solve", _write(tmp_path, "q.norms", QUIET),
            "--state", _write(tmp_path, "s.json", json.dumps(_facts("p", 600))), "--time-limit", "0.5",
            "--format", "json"]
    done = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert done.returncode == 3
    assert json.loads(done.stdout)["bound"] == "time_limit"
    assert "Traceback" not in done.stderr



class _InterruptImport:
    """A meta-path finder that raises KeyboardInterrupt when one module is imported: Ctrl-C
    arriving exactly while it loads, without racing a signal against a loaded machine."""

    def __init__(self, name: str) -> None:
        self.name = name

    def find_spec(self, name, path=None, target=None):
        if name == self.name:
            raise KeyboardInterrupt
        return None


def test_ctrl_c_while_the_installed_script_loads_the_cli_exits_130(monkeypatch, capsys):
    """The ``guardian`` script runs ``engine.__main__.run``, which imports the CLI's modules inside
    its own handler: when the script named ``engine.cli:main``, Ctrl-C in those first tenths of a
    second printed a traceback."""
    from engine.__main__ import run

    monkeypatch.delitem(sys.modules, "engine.cli", raising=False)
    monkeypatch.setattr(sys, "meta_path", [_InterruptImport("engine.cli"), *sys.meta_path])
    assert run() == 130
    assert capsys.readouterr().err == "guardian: interrupted\n"


def test_a_time_limit_binds_a_search_shorter_than_one_poll_slice():
    """The enumeration waits for clingo in 50 ms slices; a limit already spent when a quick
    search ends must still be reported (a merge had the check only inside the wait loop)."""
    program = engine.load("action a(X) for p(X).\n", limits=Limits(time_limit=1e-6))
    with pytest.raises(LimitExceeded, match="time limit"):
        program.solve(state={"p": [(1,), (2,)]}, mode="cas")


# ---------------------------------------------------------------- the grounding workers


class _Where:
    """A grounding context whose @where() records the thread that grounds."""

    def __init__(self) -> None:
        self.threads: list[int] = []

    def where(self):
        import clingo
        import threading

        self.threads.append(threading.get_ident())
        return clingo.Number(1)


def _ground_where(where: _Where, limits: Limits = Limits(max_ground_rules=None)) -> None:
    import clingo

    from engine import limits as bounds

    control = clingo.Control()
    control.add("base", [], "w(@where()).")
    bounds.ground(control, [("base", [])], bounds.Budget(limits), where)


def test_groundings_one_after_another_share_one_worker_thread():
    """Starting a thread per grounding cost ~160 us of CPU per mask step: a worker is kept."""
    import threading

    where = _Where()
    for _ in range(5):
        _ground_where(where)
    assert len(set(where.threads)) == 1 and where.threads[0] != threading.get_ident()


_MARK = __import__("contextvars").ContextVar("test_limits_mark", default="unset")


class _Marks:
    """A grounding context whose @mark() sets a context variable and @seen() reads it."""

    def mark(self):
        import clingo

        _MARK.set("set")
        return clingo.Number(1)

    def seen(self):
        import clingo

        return clingo.String(_MARK.get())


def test_a_worker_starts_each_grounding_with_no_context_variables_of_the_last():
    """A new thread per grounding started with an empty context; the kept worker must too."""
    import clingo

    from engine import limits as bounds

    budget = bounds.Budget(Limits(max_ground_rules=None))
    first, second = clingo.Control(), clingo.Control()
    first.add("base", [], "m(@mark()).")
    second.add("base", [], "s(@seen()).")
    bounds.ground(first, [("base", [])], budget, _Marks())
    bounds.ground(second, [("base", [])], budget, _Marks())
    assert [str(a.symbol) for a in second.symbolic_atoms] == ['s("unset")']


def test_a_worker_given_up_on_is_not_handed_the_next_grounding():
    """A quiet grounding past its time limit runs on in its worker: the next grounding must not
    queue behind it (it ends while the other still runs), and the busy worker is counted until
    it ends."""
    from engine import limits as bounds

    program = engine.load(QUIET, limits=Limits(time_limit=0.1, max_ground_rules=None))
    with pytest.raises(LimitExceeded, match="time limit"):
        program.solve(state=_facts("p", 250), mode="cas")
    assert bounds.busy_workers() == 1
    where = _Where()
    _ground_where(where)
    assert where.threads and bounds.busy_workers() == 1
    deadline = time.monotonic() + 120
    while bounds.busy_workers() and time.monotonic() < deadline:  # else the process exit code is 3
        time.sleep(0.05)
    assert bounds.busy_workers() == 0


def test_a_forked_child_grounds_in_its_own_worker():
    """After fork the parent's idle workers do not exist in the child: a job handed to one
    would wait forever."""
    import os

    _ground_where(_Where())  # a worker idle in the parent
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child
        where = _Where()
        _ground_where(where)
        os._exit(0 if where.threads else 1)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            assert os.waitstatus_to_exitcode(status) == 0
            return
        time.sleep(0.05)
    os.kill(pid, 9)
    pytest.fail("the forked child's grounding never ended")
