"""Fuzz the engine's readers: the rule parser, the ``.lp`` and JSON state readers and the
status-set reader, with random bytes and random token sequences of each language.

The property, for every input: the reader answers, or raises a documented error (the
``engine.GuardianError`` family: ``NormError``, ``StateError``, ``StatusSetError``, ...). Any other
exception is a failure. Inputs that reach clingo (a state solved, a status set checked, rules
compiled and solved) run in this process too, so a clingo abort (a PANIC kills the process)
shows as a non-zero exit; before each input the harness writes it to ``--last-input`` so the
crashing input is on disk afterwards. ``tests/test_fuzz.py`` runs ``--quick`` in a subprocess.

    python benchmarks/fuzz.py --quick             # CI: a few hundred inputs, seconds
    python benchmarks/fuzz.py                     # long profile: 3,000 inputs per reader
    python benchmarks/fuzz.py --examples 20000 --reader lp
    python benchmarks/fuzz.py --atheris --runs 100000 --reader rules   # coverage-guided, one reader, if installed

Prints one table row per reader: inputs tried, documented errors, clean answers, failures.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import engine  # noqa: E402
from engine.cli import read_status_set  # noqa: E402
from engine.facts import facts_text, state_to_text  # noqa: E402

# ---------------------------------------------------------------- token strategies

NORM_TOKENS = [
    "include", "param", "define", "action", "norm", "invariant", "constraint", "objective", "forbid",
    "permit", "oblige", "do", "when", "for", "requires", "adds", "deletes", "never", "not", "forbidden",
    "permitted", "obligatory", "done", "maximize", "minimize", "sum", "count", ":", ".", ",", ";", "(",
    ")", "{", "}", "=", "!=", "<", "<=", ">", ">=", "+", "-", "*", "/", "\\", "_", "#", "\n",
]
LP_TOKENS = ["#program", "#show", "#false", "#include", "#external", "#const", ":-", ".", ",", "(", ")",
             ";", "..", "-", "%", "%*", "*%", "_do", "_cand", "not", "\n", " "]
STATUS_OPS = ["Do", "P", "O", "F", "do", ""]

names = st.from_regex(r"[a-z][a-z0-9_]{0,6}", fullmatch=True)
variables = st.from_regex(r"[A-Z][a-z0-9]{0,3}", fullmatch=True)
numbers = st.one_of(st.integers(-2**40, 2**40).map(str), st.sampled_from(["0", "1.5", "2147483648", "1e9"]))
strings = st.text(max_size=6).map(lambda t: '"' + t.replace('"', "") + '"') | st.sampled_from(
    ['"\\t"', '"\\q"', '"\\x"', '"a\\nb"', '"\\\\"', '"é"'])
weird = st.sampled_from(["é", "\ufeff", "\x00", "\x7f", "\u202e", "\r", "\t", "\\", '"', "'"])


def token_text(tokens: list[str]) -> st.SearchStrategy[str]:
    token = st.one_of(st.sampled_from(tokens), names, variables, numbers, strings, weird)
    return st.lists(token, max_size=40).map(" ".join)


def _call(parts: tuple[str, list[str]]) -> str:
    name, args = parts
    return f"{name}({','.join(args)})" if args else name


# Well-formed facts too, over the rule set's predicates: these get past the grammar to clingo.
TERMS = st.recursive(st.one_of(names, numbers, strings),
                     lambda inner: st.tuples(names, st.lists(inner, min_size=1, max_size=3)).map(_call), max_leaves=6)
FACTS = st.lists(st.tuples(st.sampled_from(["p", "q", "r", "s"]) | names, st.lists(TERMS, max_size=3))
                 .map(lambda parts: _call(parts) + "."), max_size=6).map("\n".join)


def _mutate(parts: tuple[str, int, int, str]) -> str:
    """One edit of a valid text: ``length`` characters at ``position`` replaced by ``insert``."""
    text, position, length, insert = parts
    at = position % (len(text) + 1)
    return text[:at] + insert + text[at + length:]


def mutations(texts: list[str], tokens: list[str]) -> st.SearchStrategy[str]:
    """Valid texts with one random edit: most stay close enough to valid to reach the checks,
    the compiler and clingo, where token soup stops at the parser."""
    edit = st.one_of(st.sampled_from(tokens), names, variables, numbers, strings, weird, st.just(""))
    return st.tuples(st.sampled_from(texts), st.integers(0, 10**6), st.integers(0, 12), edit).map(_mutate)


SHIPPED_RULES = [(ROOT / "norms" / name).read_text() for name in ("guardian.norms", "airspace.norms")]
SHIPPED_STATES = [(ROOT / "norms" / "scenarios" / name).read_text() for name in ("figure_5_1.lp", "example_4_2.lp")]
NORM_TEXT = st.one_of(token_text(NORM_TOKENS), mutations(SHIPPED_RULES, NORM_TOKENS))
LP_TEXT = st.one_of(token_text(LP_TOKENS), FACTS, mutations(SHIPPED_STATES, LP_TOKENS))
ACTIONS = st.sampled_from(["a(x)", "b(x,1)", "a(y)", "b(x,r)"]) | TERMS
STATUS_LINE = st.tuples(st.sampled_from(STATUS_OPS), st.one_of(ACTIONS, numbers, strings, LP_TEXT)).map(" ".join)
RANDOM_BYTES = st.binary(max_size=200)
JSON_VALUE = st.recursive(
    st.none() | st.booleans() | st.integers(-2**40, 2**40) | st.floats() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
    max_leaves=12)


# A small rule set every state and status set is tried against (so inputs reach clingo).
NORMS = """action a(X) for p(X).
action b(X, Y) for p(X), q(Y).
norm n1 "no b on r": forbid b(X, Y) when r(Y).
norm n2: oblige a(X) when s(X).
"""

# ---------------------------------------------------------------- one input per reader


def _as_text(data: bytes | str) -> str:
    return data.decode("utf-8", "replace") if isinstance(data, bytes) else data


class Readers:
    """Each method reads one input: returns on a clean answer, raises a GuardianError on bad input."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.program = engine.load(NORMS)

    def _file(self, name: str, data: bytes | str) -> Path:
        path = self.folder / name
        path.write_bytes(data if isinstance(data, bytes) else data.encode("utf-8", "surrogatepass"))
        return path

    def rules(self, data: bytes | str) -> None:
        program = engine.load(self._file("fuzz.norms", data))
        program.asp()
        if program.counts()["actions"]:
            program.solve({"p": [["x"]], "q": [[1]]}, mode="cas")

    def rules_text(self, data: bytes | str) -> None:
        engine.load(_as_text(data) + "\n")

    def lp(self, data: bytes | str) -> None:
        path = self._file("fuzz.lp", data)
        state_to_text(path)
        self.program.solve(path, mode="cas")

    def lp_text(self, data: bytes | str) -> None:
        text = _as_text(data)
        facts_text(text)
        self.program.solve(text + "\n", mode="lss")

    def json(self, data: bytes | str) -> None:
        path = self._file("fuzz.json", data if isinstance(data, (bytes, str)) else json.dumps(data))
        self.program.solve(path, mode="cas")

    def json_value(self, value) -> None:
        if isinstance(value, dict):
            self.program.solve(value, mode="cas")
        path = self._file("fuzz.json", json.dumps(value))
        self.program.solve(path, mode="lss")

    def status_set(self, data: bytes | str) -> None:
        entries = read_status_set(str(self._file("fuzz.txt", data)))
        self.program.check({"p": [["x"]], "q": [[1]]}, entries, agent="x")

    def status_lines(self, lines: list[str]) -> None:
        self.program.check({"p": [["x"]], "q": [[1]]}, lines, agent="x")


# reader name -> (method, strategy)
PLAN = {
    "rules": ("rules", st.one_of(RANDOM_BYTES, NORM_TEXT)),
    "rules-text": ("rules_text", NORM_TEXT),
    "lp": ("lp", st.one_of(RANDOM_BYTES, LP_TEXT)),
    "lp-text": ("lp_text", LP_TEXT),
    "json": ("json", st.one_of(RANDOM_BYTES, JSON_VALUE.map(json.dumps))),
    "json-value": ("json_value", st.dictionaries(st.text(max_size=6), JSON_VALUE, max_size=4)),
    "status-set": ("status_set", st.one_of(RANDOM_BYTES, STATUS_LINE)),
    "status-lines": ("status_lines", st.lists(STATUS_LINE, max_size=4)),
}


class Tally:
    def __init__(self) -> None:
        self.tried = self.refused = self.answered = 0
        self.failures: list[tuple[str, str]] = []


def try_one(readers: Readers, method: str, data, tally: Tally, last_input: Path | None) -> None:
    """Read one input; a documented error or an answer passes, anything else is recorded."""
    if last_input is not None:
        last_input.write_text(repr(data))
    tally.tried += 1
    try:
        getattr(readers, method)(data)
        tally.answered += 1
    except engine.GuardianError:
        tally.refused += 1
    except Exception as err:  # the property under test: nothing else may escape
        tally.failures.append((repr(data)[:300], "".join(traceback.format_exception_only(err)).strip()[:300]))


def fuzz(reader: str, examples: int, readers: Readers, last_input: Path | None, seed: int | None) -> Tally:
    method, strategy = PLAN[reader]
    tally = Tally()

    @settings(max_examples=examples, deadline=None, database=None, derandomize=seed is not None,
              suppress_health_check=list(HealthCheck))
    @given(strategy)
    def run(data):
        try_one(readers, method, data, tally, last_input)

    run()
    return tally


def fuzz_atheris(reader: str, runs: int, readers: Readers, last_input: Path | None) -> None:
    """Coverage-guided bytes (atheris, when installed) for one reader. libFuzzer ends the process
    when done, so the reader's row is printed from the last run."""
    import atheris

    method = PLAN[reader][0]
    tally = Tally()

    def one(data: bytes) -> None:
        try_one(readers, method, data, tally, last_input)
        if tally.failures:
            print_row(reader, tally)
            raise RuntimeError(tally.failures[-1][1])  # libFuzzer keeps the crashing input
        if tally.tried == runs:
            print_row(reader, tally)

    atheris.instrument_all()
    atheris.Setup([sys.argv[0], f"-runs={runs}"], one)
    atheris.Fuzz()


def print_row(reader: str, tally: Tally) -> None:
    print(f"| {reader} | {tally.tried} | {tally.refused} | {tally.answered} | {len(tally.failures)} |", flush=True)
    for data, error in tally.failures[:5]:
        print(f"    FAIL {reader}: {error}\n        input: {data}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="CI profile: 40 inputs per reader")
    parser.add_argument("--examples", type=int, default=3000, help="inputs per reader (default %(default)s)")
    parser.add_argument("--reader", action="append", choices=sorted(PLAN), help="only these readers")
    parser.add_argument("--seed", type=int, help="derandomize hypothesis (reproducible runs)")
    parser.add_argument("--last-input", type=Path, help="write each input here before trying it")
    parser.add_argument("--atheris", action="store_true", help="coverage-guided bytes with atheris")
    parser.add_argument("--runs", type=int, default=10000, help="--atheris: inputs per reader")
    args = parser.parse_args(argv)
    examples = 40 if args.quick else args.examples
    chosen = args.reader or list(PLAN)
    failed = 0
    print("| reader | inputs tried | documented errors | clean answers | failures |")
    print("| --- | ---: | ---: | ---: | ---: |")
    if args.atheris and len(chosen) != 1:
        parser.error("--atheris fuzzes one --reader per run (libFuzzer ends the process)")
    with tempfile.TemporaryDirectory() as folder:
        readers = Readers(Path(folder))
        if args.atheris:
            fuzz_atheris(chosen[0], args.runs, readers, args.last_input)
        for reader in chosen:
            tally = fuzz(reader, examples, readers, args.last_input, args.seed)
            print_row(reader, tally)
            failed += len(tally.failures)
    print(f"\nfailures: {failed}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
