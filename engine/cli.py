"""guardian: a declarative norm engine for responsible drone defence (exit 0: answered, 2: bad input, 3: a bound was reached, 4: solve answered and an agent is infeasible, 130: interrupted)."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

from engine import limits as bounds
from engine import plugins
from engine.atomic import write_atomically
from engine.diagnostics import DEFAULT_MAX_FRONT, DEFAULT_MAX_STATUS_SETS, GuardianError, LimitExceeded
from engine.facts import read_text_file
from engine.output import json_dumps

if TYPE_CHECKING:
    from engine.program import Answer, CheckResult, Program

EXIT_OK, EXIT_BAD_INPUT, EXIT_LIMIT, EXIT_INTERRUPTED = 0, 2, 3, 130
EXIT_INFEASIBLE = 4  # `solve` answered, and some agent asked about has no feasible status set
BUILTIN_COMMANDS = frozenset({"norms", "solve", "explain"})


class UsageError(GuardianError):
    """A command-line argument that cannot be used as given."""


# ---------------------------------------------------------------- argument helpers


def parse_params(pairs: Sequence[str] | None) -> dict[str, str]:
    params: dict[str, str] = {}
    for pair in pairs or []:
        name, sep, value = pair.partition("=")
        if not sep or not name.strip() or not value.strip():
            raise UsageError(f"--param expects name=value, got {pair!r}")
        params[name.strip()] = value.strip()
    return params


def read_status_set(path: str) -> list[str]:
    """A status set file: a JSON list of strings, or one status atom per line (# comments)."""
    text = read_text_file(Path(path), "status set file", UsageError)
    if text.lstrip().startswith("["):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise UsageError(f"{path}:{err.lineno}:{err.colno}: invalid JSON: {err.msg}") from None
        except RecursionError:
            raise UsageError(f"{path}: JSON nested too deeply to be a status set") from None
        if not isinstance(data, list) or not all(isinstance(x, str) for x in data):
            raise UsageError(f"{path}: expected a JSON list of strings such as [\"Do a(x)\"]")
        return data
    return [line.split("#", 1)[0].strip() for line in text.splitlines() if line.split("#", 1)[0].strip()]


def _load(args) -> Program:
    from engine.program import load  # the parser and compiler, only for commands that read a file

    return load(Path(args.file), params=parse_params(getattr(args, "param", None)),
                include_roots=getattr(args, "include_root", None) or (), limits=_limits(args),
                valid_on=_valid_on(args))


def _valid_on(args):
    """The --valid-on date of the command, if it has one."""
    from engine.metadata import parse_day

    text = getattr(args, "valid_on", None)
    return None if text is None else parse_day(text)


def _limits(args) -> bounds.Limits:
    """The bounds the options name (each subcommand has some of them; defaults otherwise)."""
    defaults = bounds.Limits()
    given = {name: getattr(args, name, None)
             for name in ("time_limit", "max_ground_rules", "max_answers", "max_file_bytes")}
    return bounds.Limits(**{name: getattr(defaults, name) if value is None else value
                            for name, value in given.items()})


# ---------------------------------------------------------------- norms ...


def cmd_norms_check(args) -> int:
    program = _load(args)
    counts = program.counts()
    kinds = program.objective_kinds()
    if args.format == "json":
        print(json_dumps({"file": args.file, "ok": True, "counts": counts, "objectives": kinds}))
    else:
        summary = ", ".join(f"{n} {k}" for k, n in counts.items() if n)
        print(f"{args.file}: ok ({summary or 'empty'})")
        for name, kind in kinds.items():
            print(f"  objective {name}: {kind or 'monotonicity not determined by the weights signs'}")
    return EXIT_OK


def cmd_norms_lint(args) -> int:
    """Exit 0: clean (notes only); 1: warnings or lint errors; 2: the file is refused by `norms check`."""
    from engine.lint import lint_file

    params = {name: _param_value(name, value) for name, value in parse_params(args.param).items()}
    with bounds.file_bound(_limits(args).max_file_bytes):
        result = lint_file(Path(args.file), params, args.include_root or (), _valid_on(args))
    counted = [f for f in result.findings if f.severity != "note"]
    if args.format == "json":
        print(json_dumps({"file": args.file, "ok": not counted, "refused": result.refused,
                          "findings": [f.to_dict() for f in result.findings]}, indent=2))
    else:
        for finding in result.findings:
            print(finding.render(result.sources))
        errors = sum(f.severity == "error" for f in counted)
        print(f"{args.file}: {errors} error(s), {len(counted) - errors} warning(s)")
    return EXIT_BAD_INPUT if result.refused else (1 if counted else EXIT_OK)


def cmd_norms_test(args) -> int:
    """Exit 0: every scenario passed; 1: a scenario failed or could not run; 2: a bad test file."""
    from engine import scenarios

    quiet = args.format == "json"
    outcomes, seconds = scenarios.run_paths(args.paths, report=(lambda line: None) if quiet else print)
    if quiet:
        print(json_dumps({"passed": sum(o.passed for o in outcomes), "total": len(outcomes),
                          "seconds": round(seconds, 3), "scenarios": [o.to_dict() for o in outcomes]}, indent=2))
    else:
        print("\n".join(scenarios.summary_lines(outcomes, seconds)))
    return EXIT_OK if all(o.passed for o in outcomes) else 1


def cmd_norms_fmt(args) -> int:
    """Rewrite each file in the canonical layout (atomically); --check: exit 1 if one would change."""
    from engine.fmt import format_text

    changed = []
    for name in args.files:
        path = Path(name)
        if path.suffix != ".norms":
            raise UsageError(f"not a norm file: {name} (norm files end in `.norms`)")
        with bounds.file_bound(_limits(args).max_file_bytes):
            bounds.check_rule_file_size(path)  # before reading: formatting parses the whole file
        text = read_text_file(path, "norm file", UsageError)
        formatted = format_text(text, name)
        if formatted == text:
            continue
        changed.append(name)
        if not args.check:
            write_atomically(path, formatted)
    for name in changed:
        print(f"{'would reformat' if args.check else 'reformatted'} {name}")
    return 1 if changed and args.check else EXIT_OK


def cmd_norms_diff(args) -> int:
    """Exit 0: no difference in the states searched; 1: differences (listed); 2: bad input."""
    from engine import semantic_diff
    from engine.program import load

    old, new = (load(Path(name), include_roots=args.include_root or (), limits=_limits(args))
                for name in (args.old, args.new))
    if args.domain is not None:
        states = semantic_diff.domain_states(args.domain, args.max_states)
    elif args.states.is_dir():
        states = semantic_diff.folder_states(args.states, args.max_states)
    else:
        raise UsageError(f"--states {args.states}: not a folder")
    from engine.explain import progress_line

    show = progress_line("states searched")
    differences, searched = semantic_diff.compare(old, new, states, progress=lambda n: show(n, args.max_states))
    if searched and sys.stderr.isatty() and searched < args.max_states:
        print(file=sys.stderr)  # end the progress line
    if args.format == "json":
        print(json_dumps({"old": args.old, "new": args.new, "states_searched": searched,
                          "differences": [d.to_dict() for d in differences]}, indent=2))
    else:
        for difference in differences:
            print(difference.text(args.old, args.new))
        print(f"{len(differences)} difference(s) in {searched} state(s) searched")
    return 1 if differences else EXIT_OK


def _param_value(name: str, value: str) -> Fraction:
    try:
        return Fraction(value)
    except (ValueError, ZeroDivisionError):
        raise UsageError(f"--param {name}: expected a number, got {value!r}") from None


def cmd_norms_compile(args) -> int:
    program = _load(args)
    print(program.asp(joint=args.joint, with_meta=args.with_meta))
    return EXIT_OK


# ---------------------------------------------------------------- solve


def cmd_solve(args) -> int:
    from engine.state_vocabulary import check_state

    program = _load(args)
    check_state(program.table.facts, args.state)  # a declared vocabulary refuses unknown facts
    if args.mode == "check-poss":
        if not args.status_set:
            raise UsageError("--mode check-poss needs --status-set FILE")
        agent = args.agent[0] if args.agent else None
        result = program.check_poss(args.state, read_status_set(args.status_set), agent=agent, joint=args.joint,
                                    time_limit=args.time_limit)
        print(json_dumps({"mode": "check-poss", **result.to_dict()}, indent=2) if args.format == "json"
              else format_check_poss(result))
        return EXIT_OK
    if args.mode == "check":
        if not args.status_set:
            raise UsageError("--mode check needs --status-set FILE")
        agent = args.agent[0] if args.agent else None
        result = program.check(args.state, read_status_set(args.status_set), agent=agent, joint=args.joint)
        print(json_dumps({"mode": "check", **result.to_dict()}, indent=2) if args.format == "json"
              else format_check(result))
        return EXIT_OK
    answer = program.solve(args.state, mode=args.mode, agents=args.agent or None, limit=args.limit,
                           joint=args.joint, max_status_sets=args.max_status_sets,
                           explain=True, choose=args.choose, time_limit=args.time_limit,
                           all_front=args.all, max_front=args.max_front)
    print(json_dumps(answer.to_dict(), indent=2) if args.format == "json" else format_answer(answer))
    return EXIT_INFEASIBLE if any(not result.feasible for result in answer.agents.values()) else EXIT_OK


def cmd_explain(args) -> int:
    """Exit 0 with the explanation (whatever its answer), 2 on bad input."""
    from engine import explain
    from engine.state_vocabulary import check_state

    program = _load(args)
    check_state(program.table.facts, args.state)
    if args.why is not None:
        result = explain.why(program, args.state, args.why, joint=args.joint)
    elif args.why_not is not None:
        result = explain.why_not(program, args.state, args.why_not, joint=args.joint)
    else:
        if not args.agent and not args.joint:
            raise UsageError("--why-infeasible needs --agent NAME (or --joint)")
        result = explain.why_infeasible(program, args.state, args.agent, joint=args.joint,
                                        progress=explain.progress_line("trying"))
    print(json_dumps(result.to_dict(), indent=2) if args.format == "json" else result.text())
    return EXIT_OK


def format_answer(answer: Answer) -> str:
    lines: list[str] = []
    for agent, result in answer.agents.items():
        status = "feasible" if result.feasible else "INFEASIBLE"
        lines.append(f"agent {agent}: {status}")
        if result.reason:
            lines.append(f"  reason: {result.reason}")
        if result.lss is not None:
            lines.append(f"  least status set ({len(result.lss)} atoms):")
            width = max((len(a) for a in result.lss), default=0)
            for atom in result.lss:
                why = "; ".join((result.sources or {}).get(atom, [])) or "closure"
                lines.append(f"    {atom:<{width}}  <- {why}")
        if answer.mode == "cas" and result.feasible:
            more = "" if result.complete else " (limit reached: more exist)"
            lines.append(f"  concurrent action sets ({len(result.cas)}){more}:")
            lines.extend(f"    {{{', '.join(cas)}}}" for cas in result.cas)
        if result.poss is not None:
            proven = "" if result.poss.get("optimal") else " (NOT proven optimal: time limit)"
            lines.append(f"  Pareto-optimal status set{proven}: {_objectives_text(result.poss)}")
            lines.append(f"    do {{{', '.join(result.poss['cas'])}}}")
            lines.append(f"    status set {{{', '.join(result.poss['status_set'])}}}")
        if result.front is not None:
            lines.append(f"  Pareto front ({len(result.front)} points):")
            for point in result.front:
                lines.append(f"    {_objectives_text(point)}  do {{{', '.join(point['cas'])}}}")
                for extra in point.get("status_sets", []):
                    lines.append(f"        {{{', '.join(extra)}}}")
        if answer.mode == "full" and result.feasible:
            more = "" if result.complete else " (limit reached: more exist)"
            lines.append(f"  feasible status sets ({len(result.status_sets)}){more}:")
            lines.extend(f"    {{{', '.join(ss)}}}" for ss in result.status_sets)
    return "\n".join(lines) if lines else "no agents (no declared action exists in this state)"


def _objectives_text(point: dict) -> str:
    return ", ".join(f"{name}={value}" for name, value in point["objectives"].items())


def format_check_poss(result) -> str:
    from engine.program import CheckResult

    if not result.feasible:
        return format_check(CheckResult(False, result.violations, result.agent))
    values = ", ".join(f"{k}={v}" for k, v in result.objectives.items())
    if result.poss:
        return f"agent {result.agent}: the status set is Pareto-optimal ({values})"
    better = result.dominating
    return (f"agent {result.agent}: the status set ({values}) is dominated by "
            f"({_objectives_text(better)}): {{{', '.join(better['status_set'])}}}")


def format_check(result: CheckResult) -> str:
    if result.feasible:
        return f"agent {result.agent}: the status set is feasible"
    lines = [f"agent {result.agent}: the status set is NOT feasible"]
    lines.extend(f"  - {v.message}" for v in result.violations)
    return "\n".join(lines)


# ---------------------------------------------------------------- parser


def build_parser(argv: Sequence[str] = ()) -> argparse.ArgumentParser:
    """The ``guardian`` parser. Plugin commands get a stub (their help line only), except the one
    ``argv`` calls, whose consumer module is imported to add its full subparser."""
    parser = _Parser(prog="guardian", description=__doc__.splitlines()[0] if __doc__ else None)
    _Parser.json_errors = _asks_json(argv)
    parser.add_argument("--version", action=_Version, nargs=0, help="show the installed version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    norms = sub.add_parser("norms", help="check, lint, test, format, diff or compile norm files")
    norms_sub = norms.add_subparsers(dest="norms_command", metavar="ACTION")
    norms_sub.required = True
    check = norms_sub.add_parser("check", help="parse and check a norm file, report counts")
    _file_args(check)
    check.add_argument("--format", choices=["text", "json"], default="text")
    check.set_defaults(run=cmd_norms_check)
    lint = norms_sub.add_parser("lint", help="report mistakes that pass `check`: unknown predicates, unused "
                                "variables, norms that never fire, ... (exit 1 on findings)")
    _file_args(lint)
    lint.add_argument("--format", choices=["text", "json"], default="text")
    lint.set_defaults(run=cmd_norms_lint)
    test = norms_sub.add_parser("test", help="run the scenario tests (*.test) of rule sets (exit 1 on a failure)")
    test.add_argument("paths", nargs="+", metavar="PATH", help="a .test file or a folder searched for them")
    test.add_argument("--format", choices=["text", "json"], default="text")
    test.set_defaults(run=cmd_norms_test)
    fmt = norms_sub.add_parser("fmt", help="rewrite norm files in the canonical layout (comments kept)")
    fmt.add_argument("files", nargs="+", metavar="FILE", help="norm files (.norms); includes are not followed")
    fmt.add_argument("--check", action="store_true", help="change nothing; exit 1 if a file would be reformatted")
    fmt.add_argument("--max-file-bytes", type=_positive, metavar="BYTES",
                     help=f"refuse a file above this size (default {bounds.DEFAULT_MAX_FILE_BYTES:,})")
    fmt.set_defaults(run=cmd_norms_fmt)
    diff = norms_sub.add_parser("diff", help="states where two rule sets give the agents different CASs")
    diff.add_argument("old", metavar="OLD", help="the old norm file (.norms)")
    diff.add_argument("new", metavar="NEW", help="the new norm file (.norms)")
    where = diff.add_mutually_exclusive_group(required=True)
    where.add_argument("--domain", type=Path, metavar="FILE",
                       help="candidate facts (.lp/.json): every subset is a state, smallest first")
    where.add_argument("--states", type=Path, metavar="DIR", help="a folder of states (.lp/.json)")
    diff.add_argument("--max-states", type=_positive, default=512, metavar="N",
                      help="search at most N states (default %(default)s)")
    diff.add_argument("--include-root", action="append", metavar="DIR", type=_folder, help="as for `norms check`")
    diff.add_argument("--max-file-bytes", type=_positive, metavar="BYTES", help="as for `norms check`")
    diff.add_argument("--time-limit", type=_time_limit, metavar="SECONDS", help="per solve, as for `solve`")
    diff.add_argument("--format", choices=["text", "json"], default="text")
    diff.set_defaults(run=cmd_norms_diff)
    comp = norms_sub.add_parser("compile", help="print the generated ASP program")
    _file_args(comp)
    comp.add_argument("--joint", action="store_true", help="compile for joint (all agents at once) reasoning")
    comp.add_argument("--with-meta", action="store_true", help="also print the meta-encoding")
    comp.set_defaults(run=cmd_norms_compile)

    solve = sub.add_parser("solve", help="least status set, CASs, feasible status sets, or check one")
    _file_args(solve)
    solve.add_argument("--state", required=True, type=Path,
                       help="state file: .lp facts or .json {\"pred\": [[args]]} (any other name is an error)")
    solve.add_argument("--mode", choices=["lss", "cas", "full", "check", "poss", "front", "check-poss"],
                       default="cas", help="what to compute (default %(default)s)")
    solve.add_argument("--agent", action="append", metavar="NAME", help="agent(s) to answer for (repeatable)")
    solve.add_argument("--status-set", metavar="FILE", help="status set to check (--mode check)")
    solve.add_argument("--joint", action="store_true", help="reason about all agents at once")
    solve.add_argument("--limit", type=_positive, help="at most this many answers per agent")
    solve.add_argument("--max-status-sets", type=_positive, default=DEFAULT_MAX_STATUS_SETS,
                       help="refuse --mode full above this many feasible status sets (default %(default)s)")
    solve.add_argument("--choose", metavar="METHOD",
                       help="pick one POSS from the front: random[:seed], weighted:name=w,..., "
                       "centrality[:betweenness|pagerank]")
    solve.add_argument("--all", action="store_true", help="--mode front: list every FSS on the front")
    solve.add_argument("--time-limit", type=_time_limit, metavar="SECONDS",
                       help=f"stop past this many seconds, exit 3 (default {bounds.DEFAULT_TIME_LIMIT:g}, at most "
                       f"{bounds.MAX_TIME_LIMIT:g}); poss/front: per agent, poss reports its best set, flagged "
                       "not optimal")
    solve.add_argument("--max-ground-rules", type=_positive, metavar="N",
                       help=f"stop grounding past N ground rules, exit 3 (default {bounds.DEFAULT_MAX_GROUND_RULES:,})")
    solve.add_argument("--max-answers", type=_positive, metavar="N",
                       help=f"--mode cas lists at most N CASs per agent, complete: false beyond "
                       f"(default {bounds.DEFAULT_MAX_ANSWERS:,})")
    solve.add_argument("--max-front", type=_positive, default=DEFAULT_MAX_FRONT, help="refuse fronts above this size")
    solve.add_argument("--format", choices=["text", "json"], default="text")
    solve.set_defaults(run=cmd_solve)

    expl = sub.add_parser("explain", help="why a status atom holds, why an action is in no CAS, why an agent "
                          "is infeasible")
    _file_args(expl)
    expl.add_argument("--state", required=True, type=Path, help="state file (.lp or .json)")
    question = expl.add_mutually_exclusive_group(required=True)
    question.add_argument("--why", metavar="STATUS_ATOM", help='e.g. "F fire_at_drone(b1,r1)": the rules behind it')
    question.add_argument("--why-not", metavar="ACTION", help="e.g. fire_at_drone(b1,r1): every reason it is in no CAS")
    question.add_argument("--why-infeasible", action="store_true",
                          help="the minimal clashing sets of norms/constraints/invariants (unsatisfiable "
                               "cores) and the smallest state changes (+/- facts) that make the agent feasible")
    expl.add_argument("--agent", metavar="NAME", help="the agent (--why-infeasible)")
    expl.add_argument("--joint", action="store_true", help="reason about all agents at once")
    expl.add_argument("--format", choices=["text", "json"], default="text")
    expl.set_defaults(run=cmd_explain)

    called = _command_word(argv)
    if called not in BUILTIN_COMMANDS:  # reading the entry points costs more than a fast command
        _add_plugins(sub, called)
    return parser


class _Parser(argparse.ArgumentParser):
    """argparse, whose usage errors under ``--format json`` also print a JSON object on stdout."""

    json_errors = False

    def error(self, message: str):
        if _Parser.json_errors:
            print(json_dumps({"error": "bad input", "message": message, "file": None, "line": None, "column": None}))
        super().error(message)


def _asks_json(argv: Sequence[str]) -> bool:
    words = list(argv)
    return "--format=json" in words or any(a == "--format" and b == "json" for a, b in zip(words, words[1:]))


def _add_plugins(sub: argparse._SubParsersAction, called: str | None) -> None:
    """The consumers' commands (entry points ``guardian.commands``, see engine/plugins.py)."""
    for name, command in plugins.discover(reserved=BUILTIN_COMMANDS).items():
        if name != called:
            sub.add_parser(name, help=command.help, add_help=False)
            continue
        command.load(name)(sub)
        if name not in sub.choices:
            raise plugins.PluginError(f"the plugin command {name!r} ({command.register}) did not add a "
                                      f"subcommand of that name")
        sub.choices[name].set_defaults(plugin=(name, command))  # main() reports its missing extra


def _command_word(argv: Sequence[str]) -> str | None:
    """The subcommand ``argv`` calls: its first word that is not an option (``guardian`` itself
    takes only --help and --version)."""
    return next((word for word in argv if not word.startswith("-")), None)


class _Version(argparse.Action):
    """``--version``, reading the package metadata only when asked (it costs a fast command ~20 ms)."""

    def __call__(self, parser, namespace, values, option_string=None):
        from importlib.metadata import PackageNotFoundError, version

        try:
            text = version("guardian")
        except PackageNotFoundError:  # run from a source tree that was never installed
            text = "unknown (not installed)"
        print(f"guardian {text}")  # on stdout, as argparse's own version action
        parser.exit()


def _file_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="norm file (.norms)")
    parser.add_argument("--param", action="append", metavar="NAME=VALUE", help="override a param (repeatable)")
    parser.add_argument("--include-root", action="append", metavar="DIR", type=_folder,
                        help="a folder includes may also resolve in (repeatable; default: the file's folder tree)")
    parser.add_argument("--max-file-bytes", type=_positive, metavar="BYTES",
                        help=f"refuse a rule file or include above this size (default {bounds.DEFAULT_MAX_FILE_BYTES:,})")
    parser.add_argument("--valid-on", metavar="YYYY-MM-DD",
                        help="keep only the norms in force on this date (their valid_from / valid_to)")


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def _folder(text: str) -> str:
    # a file here would silently widen nothing: includes resolve inside folders only
    if not Path(text).is_dir():
        raise argparse.ArgumentTypeError(f"not a folder: {text!r}")
    return text


def _time_limit(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and 0 < value <= bounds.MAX_TIME_LIMIT):
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds up to {bounds.MAX_TIME_LIMIT:g} "
                                         f"(a week), got {text!r}")
    return value


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; Ctrl-C ends it with exit 130 and one line, never a traceback."""
    try:
        return _main(argv)
    except KeyboardInterrupt:
        print("guardian: interrupted", file=sys.stderr)
        return _leave(EXIT_INTERRUPTED)


def _leave(code: int) -> int:
    """``code``; if a grounding given up on is still inside clingo, the process ends here:
    waiting for it could take minutes, and tearing clingo down under it is not safe."""
    if bounds.busy_workers():
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def _report_limit(err: LimitExceeded, args) -> int:
    """A reached bound: its message, and under --format json a JSON object on stdout too."""
    if getattr(args, "format", "text") == "json":
        print(json_dumps({"error": "limit", "bound": err.bound, "limit": err.limit, "message": str(err)}))
    print(f"limit reached: {err}", file=sys.stderr)
    return _leave(EXIT_LIMIT)


def _error_object(err: GuardianError) -> dict:
    """Bad input under --format json: a JSON object on stdout (the words stay on stderr)."""
    span = getattr(err, "span", None)
    return {"error": "bad input", "message": getattr(err, "message", None) or str(err).splitlines()[0],
            "file": span.filename if span else None, "line": span.line if span else None,
            "column": span.column if span else None}


def _main(argv: Sequence[str] | None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        parser = build_parser(argv)
    except plugins.PluginError as err:
        print(str(err), file=sys.stderr)
        return EXIT_BAD_INPUT
    args = parser.parse_args(argv)
    runner = getattr(args, "run", None) or getattr(args, "func", None)
    if runner is None:
        parser.error(f"'{args.command}' needs a subcommand (see guardian {args.command} --help)")
    try:
        code = runner(args)
        return EXIT_OK if code is None else int(code)
    except LimitExceeded as err:
        return _report_limit(err, args)
    except GuardianError as err:
        if getattr(args, "format", "text") == "json":
            print(json_dumps(_error_object(err)))
        print(str(err), file=sys.stderr)
        return EXIT_BAD_INPUT
    except ModuleNotFoundError as err:  # a plugin command that imports its extra's packages late
        name, command = getattr(args, "plugin", (None, None))
        missing = command.missing_extra(name, err) if command else None
        if missing is None:
            raise
        print(str(missing), file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
