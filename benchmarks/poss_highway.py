"""The POSS experiments of the seed's section 4.7 on the highway testbed: Tables 4.2 and 4.3 and a
plot like Figure 4.3.

For each parameter of Table 4.1 varied alone (the others at their defaults: 10 cars of each
colour, 6 lanes, length 80), a scenario is generated and, for ``--agents`` cars of it, one agent
decision is timed for every reference algorithm of ``engine.reference_pareto`` (on the engine's
ground program, ``Program.ground``, and the car's plain-Python objectives,
``highway.ground_objectives``) and for the engine's ``poss`` and ``front`` modes (``norms/highway_objectives.norms``).  As in the seed, the anti-monotonic
algorithms and Baseline (A-M) use LSP, EMP, CSP as written (penalties); the monotonic ones and
Baseline (M) use the same sums with the sign flipped.

Every reference run has a time limit (``--time-limit``): a run that hits it is reported as a
timeout and counts with the limit as its time (so a gain against a timed-out baseline is a
lower bound, marked ``>=``).

Outputs: a markdown report (per-setting mean times, Table 4.2 gains, Table 4.3 relative quality)
on stdout or ``--out FILE.md``, JSON with ``--json FILE``, and ``--plot FILE.png``.

    python benchmarks/poss_highway.py --quick              # CI size, < 60 s
    python benchmarks/poss_highway.py --small              # sizes where the baseline finishes
    python benchmarks/poss_highway.py --agents 10 --time-limit 30 --out docs/poss_highway.md --plot poss.png
    python benchmarks/poss_highway.py --climb [--quick]   # instances where W-A-M climbs levels

``--climb`` (``highway.climbing``): instances where the least status set is infeasible and W-A-M
must climb to level ``2 * escorts + 1``, for growing numbers of cars and escorts; the engine's
``front`` (median of ``--repeats`` warm calls) side by side with W-A-M in one run, and whether
W-A-M's answer lies on the engine's front.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import engine  # noqa: E402
from engine import reference as R  # noqa: E402
from engine import reference_pareto as RP  # noqa: E402
from engine.ground import GroundActionConstraint, GroundProgram  # noqa: E402
import highway as H  # noqa: E402
from highway import climbing  # noqa: E402

ANTI = ("baseline (A-M)", "W-A-M", "S-A-M")
MONO = ("baseline (M)", "W-M-approx", "S-M-approx")
ENGINE = ("engine poss", "engine front")
ALGS = ANTI + MONO
PARAMS = ("red", "orange", "green", "lanes", "length")
LABEL = {"red": "# red cars", "orange": "# orange cars", "green": "# green cars", "lanes": "# lanes",
         "length": "Highw. len."}
SMALL_DEFAULTS = {"red": 1, "green": 1, "orange": 1, "lanes": 3, "length": 20}
SMALL_VALUES = {"red": (1, 2, 3), "orange": (1, 2, 3), "green": (1, 2, 3), "lanes": (3, 4, 5), "length": (20, 30, 40)}
MOTION = ("accel(", "decel(", "continue(", "go_left(", "go_right(", "exit(")


def restrict(gp: GroundProgram, keep) -> GroundProgram:
    """The ground program on the actions ``keep`` accepts (``--scope motion``): the other actions,
    the rules about them and the action constraints that mention them are dropped.  With no
    pending requests and objectives about motion only, the dropped messaging actions do not
    change which objective vectors are reachable."""
    acts = frozenset(a for a in gp.actions if keep(a))
    rules = tuple(r for r in gp.rules if r.head[1] in acts and all(b[1] in acts or b in gp.given for b in r.body))
    constraints: list[GroundActionConstraint] = []
    for c in gp.action_constraints:
        if not c.body <= acts:
            continue  # a body action that is never done: the constraint never fires
        if c.head is not None and c.head not in acts and (c.head not in gp.actions):
            constraints.append(c)  # another agent's action: read from the state as before
        elif c.head is None or c.head in acts:
            constraints.append(c)
        else:
            constraints.append(GroundActionConstraint(c.name, c.body))  # head never done: a denial
    return GroundProgram(acts, gp.pre & acts, rules, tuple(constraints), gp.invariants, gp.state,
                         {a: e for a, e in gp.adds.items() if a in acts},
                         {a: e for a, e in gp.deletes.items() if a in acts}, gp.given)


@dataclass
class Run:
    param: str
    value: int
    car: str
    alg: str
    seconds: float
    timeout: bool
    values: dict[str, int] | None = None
    note: str = ""


@dataclass
class Setting:
    param: str
    value: int
    runs: list[Run] = field(default_factory=list)
    ideal: dict[str, dict[str, int]] = field(default_factory=dict)  # car -> best value per objective (M)


def flipped_program():
    text = H.OBJECTIVES.read_text(encoding="utf-8").replace("minimize count", "maximize count")
    text = text.replace('include "highway.norms".', f'include "{H.NORMS.as_posix()}".')
    return engine.load(text, include_roots=[H.NORMS.parent])


def run_setting(param: str, value: int, args, programs) -> Setting:
    kw = dict(args.defaults)
    kw[param] = value
    sc = H.generate(kw["red"], kw["green"], kw["orange"], kw["lanes"], kw["length"], seed=args.seed)
    cars = sorted(sc.cars, key=H._car_key)
    step = max(1, len(cars) // args.agents)
    chosen = cars[::step][: args.agents]
    setting = Setting(param, value)
    state = sc.state()
    anti_prog, mono_prog = programs
    ground = (anti_prog or engine.load(H.OBJECTIVES)).ground(state)
    if args.scope == "motion":
        ground = restrict(ground, lambda a: a.startswith(MOTION))
    for car in chosen:
        gp = R.GroupView.of(ground, car)  # the car's part, cut once for all six algorithms
        anti = H.ground_objectives(sc, car)
        mono = [RP.flip(o) for o in anti]
        for alg in ALGS:
            fn = {"baseline (A-M)": RP.poss_baseline, "baseline (M)": RP.poss_baseline, "W-A-M": RP.poss_wam,
                  "S-A-M": RP.poss_sam, "W-M-approx": RP.poss_wma, "S-M-approx": RP.poss_sma}[alg]
            objs = anti if alg in ANTI else mono
            extra = {"tau": args.tau, "seed": args.seed} if "approx" in alg else {}
            t0 = time.perf_counter()
            try:
                r = fn(gp, objs, car, time_limit=args.time_limit, **extra)
                setting.runs.append(Run(param, value, car, alg, time.perf_counter() - t0, False, r.values,
                                        "" if r.status_set is not None else "bottom"))
            except RP.ReferenceTimeout:
                setting.runs.append(Run(param, value, car, alg, time.perf_counter() - t0, True))
        if not args.no_engine:
            for alg, mode in (("engine poss", "poss"), ("engine front", "front")):
                t0 = time.perf_counter()
                a = anti_prog.solve(state, mode=mode, agents=[car], time_limit=args.time_limit)[car]
                dt = time.perf_counter() - t0
                vals = (a.poss or (a.front or [{}])[0]).get("objectives") if a.feasible else None
                setting.runs.append(Run(param, value, car, alg, dt, not a.complete, vals))
            m = mono_prog.solve(state, mode="front", agents=[car], time_limit=args.time_limit)[car]
            if m.feasible and m.front:
                setting.ideal[car] = {k: max(p["objectives"][k] for p in m.front) for k in m.front[0]["objectives"]}
    return setting


def mean_time(setting: Setting, alg: str) -> tuple[float, bool]:
    runs = [r for r in setting.runs if r.alg == alg]
    if not runs:
        return float("nan"), False
    return statistics.mean(r.seconds for r in runs), any(r.timeout for r in runs)


def gain(setting: Setting, alg: str) -> tuple[float, bool]:
    """1 - time(Alg)/time(Baseline) (seed, section 4.7.1), the matching baseline; ``True`` when
    the baseline timed out (the gain is a lower bound)."""
    base = "baseline (A-M)" if alg in ANTI or alg in ENGINE else "baseline (M)"
    tb, base_out = mean_time(setting, base)
    ta, _ = mean_time(setting, alg)
    return 1 - ta / tb if tb > 0 else float("nan"), base_out


def quality(setting: Setting, alg: str, objective: str) -> float | None:
    """Mean relative quality value(objf, Alg) / value(objf, exact) for the monotonic variant
    (higher is better), the exact value being the best one on the engine's exact front (100%
    when that is 0 and Alg reaches it)."""
    ratios = []
    for r in setting.runs:
        if r.alg != alg or r.timeout or r.values is None or r.car not in setting.ideal:
            continue
        best = setting.ideal[r.car][objective]
        got = r.values[objective]
        ratios.append(1.0 if best == 0 and got == 0 else (got / best if best else 0.0))
    return statistics.mean(ratios) if ratios else None


def fmt_s(t: float, out: bool) -> str:
    return f"{'>=' if out else ''}{t * 1000:.1f} ms"


def report(settings: list[Setting], args) -> str:
    preset = "small highways (`--small`)" if args.small else "Table 4.1"
    lines = [f"# POSS on the highway (seed section 4.7), {preset}, scope `{args.scope}`", "",
             f"{args.agents} agent decisions per setting, seed {args.seed}, tau = {args.tau}, "
             f"time limit {args.time_limit:g} s per reference run (`>=`: some run hit it).", "",
             "## Mean time per agent decision", ""]
    cols = list(ALGS) + ([] if args.no_engine else list(ENGINE))
    lines.append("| parameter | value | " + " | ".join(cols) + " |")
    lines.append("|---|---|" + "---|" * len(cols))
    for s in settings:
        lines.append(f"| {LABEL[s.param]} | {s.value} | " + " | ".join(fmt_s(*mean_time(s, a)) for a in cols) + " |")
    lines += ["", "## Table 4.2: average performance gain vs. Baseline", "",
              "`1 - time(Alg)/time(Baseline)` with the baseline of the same objectives (A-M or M); "
              "`>=` where the baseline hit the time limit.", ""]
    gcols = ["W-A-M", "S-A-M", "W-M-approx", "S-M-approx"]
    lines.append("| varying parameter | " + " | ".join(gcols) + " |")
    lines.append("|---|" + "---|" * len(gcols))
    for p in PARAMS:
        group = [s for s in settings if s.param == p]
        if not group:
            continue
        cells = []
        for a in gcols:
            gs = [gain(s, a) for s in group]
            vals = [g for g, _ in gs if g == g]
            cells.append((">=" if any(o for _, o in gs) else "") + (f"{100 * statistics.mean(vals):.2f}%" if vals else "n/a"))
        lines.append(f"| {LABEL[p]} | " + " | ".join(cells) + " |")
    if not args.no_engine:
        lines += ["", "## Table 4.3: average relative quality vs. the exact front (monotonic variants)", "",
                  "value(objf, Alg) / best value of objf on the engine's exact front, runs that "
                  "finished only.", ""]
        lines.append("| varying parameter | W-M LSP | W-M EMP | W-M CSP | S-M LSP | S-M EMP | S-M CSP |")
        lines.append("|---|---|---|---|---|---|---|")
        for p in PARAMS:
            group = [s for s in settings if s.param == p]
            if not group:
                continue
            cells = []
            for a in ("W-M-approx", "S-M-approx"):
                for o in ("lsp", "emp", "csp"):
                    qs = [q for s in group if (q := quality(s, a, o)) is not None]
                    cells.append(f"{100 * statistics.mean(qs):.1f}%" if qs else "n/a")
            lines.append(f"| {LABEL[p]} | " + " | ".join(cells) + " |")
        engine_times = [r.seconds for s in settings for r in s.runs if r.alg == "engine front"]
        wam_times = [r.seconds for s in settings for r in s.runs if r.alg == "W-A-M"]
        if engine_times and wam_times:
            lines += ["", f"Engine front: median {statistics.median(engine_times) * 1000:.1f} ms per agent "
                          f"decision; reference W-A-M: median {statistics.median(wam_times) * 1000:.1f} ms."]
    return "\n".join(lines) + "\n"


def plot(settings: list[Setting], path: str, args) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(15, 8))
    cols = list(ALGS) + ([] if args.no_engine else list(ENGINE))
    for ax, p in zip(axes.flat, PARAMS):
        group = [s for s in settings if s.param == p]
        if not group:
            ax.set_visible(False)
            continue
        xs = [s.value for s in group]
        for a in cols:
            ys = [mean_time(s, a)[0] for s in group]
            colour = "tab:orange" if a in MONO else ("tab:blue" if a in ANTI else "tab:green")
            style = "--" if a.startswith("baseline") else ("-." if a in ENGINE else "-")
            marker = {"b": "s", "W": "o", "S": "^"}.get(a[0], "D" if a == "engine poss" else "v")
            ax.plot(xs, ys, style, marker=marker, color=colour, label=a, alpha=0.85)
        ax.set_yscale("log")
        ax.set_xlabel(LABEL[p])
        ax.set_ylabel("seconds per decision")
    axes.flat[-1].set_visible(False)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower right", bbox_to_anchor=(0.98, 0.1))
    fig.suptitle(f"POSS runtimes on the highway (like Figure 4.3; limit {args.time_limit:g} s)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)


CLIMB_SIZES = ((1, 0), (1, 1), (2, 1), (3, 1), (2, 2), (3, 2), (4, 2), (3, 3))
CLIMB_QUICK = ((1, 0), (1, 1), (2, 1))


def climb_row(cars: int, escorts: int, prog, args) -> dict:
    """One ``--climb`` instance: engine front (median of warm calls) and W-A-M, side by side."""
    inst = climbing.instance(cars, escorts, seed=args.seed)
    front = prog.solve(inst.state, mode="front", agents=[inst.car])[inst.car]  # warm-up: compile, caches
    times, cpu = [], []
    for _ in range(args.repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        front = prog.solve(inst.state, mode="front", agents=[inst.car])[inst.car]
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)  # all threads of the process: the load-independent figure
    view = R.GroupView.of(prog.ground(inst.state), inst.car)
    objectives = H.ground_objectives(inst.scenario, inst.car)
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        wam = RP.poss_wam(view, objectives, inst.car, time_limit=args.time_limit)
        wam_out, wam_values, inspected = False, wam.values, wam.inspected
    except RP.ReferenceTimeout:
        wam_out, wam_values, inspected = True, None, None
    wam_s, wam_cpu = time.perf_counter() - t0, time.process_time() - c0
    points = [p["objectives"] for p in front.front or []]
    return {"cars": 3 * cars, "escorts": escorts, "level": inst.first_feasible_level,
            "free": len(view.actions), "engine_ms": statistics.median(times) * 1000,
            "engine_cpu_ms": statistics.median(cpu) * 1000, "wam_s": wam_s, "wam_cpu_s": wam_cpu, "wam_timeout": wam_out, "inspected": inspected, "points": len(points),
            "on_front": None if wam_values is None else wam_values in points}


def climb_report(rows: list[dict], args) -> str:
    lines = ["# POSS front where W-A-M climbs levels (`--climb`, highway.climbing)", "",
             f"seed {args.seed}; engine front: median of {args.repeats} warm calls; W-A-M: one run, "
             f"time limit {args.time_limit:g} s wall (`>=`: it hit the limit). Wall and CPU (process) "
             "times: on a loaded machine the CPU time is the figure to compare; the ratio is CPU/CPU.", "",
             "| cars | escorts | W-A-M level | car's actions | engine front ms wall | engine front ms CPU "
             "| W-A-M s wall | W-A-M s CPU | W-A-M candidates | front points | W-A-M on the front "
             "| W-A-M / engine (CPU) |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|"]
    for r in rows:
        mark = ">=" if r["wam_timeout"] else ""
        on = {None: "n/a", True: "yes", False: "**no**"}[r["on_front"]]
        lines.append(f"| {r['cars']} | {r['escorts']} | {r['level']} | {r['free']} | {r['engine_ms']:.1f} | "
                     f"{r['engine_cpu_ms']:.1f} | {mark}{r['wam_s']:.3f} | {mark}{r['wam_cpu_s']:.3f} | "
                     f"{r['inspected'] if r['inspected'] is not None else '-'} | {r['points']} | {on} | "
                     f"{mark}{r['wam_cpu_s'] * 1000 / max(r['engine_cpu_ms'], 1e-3):.0f}x |")
    return "\n".join(lines) + "\n"


def run_climb(args) -> int:
    prog = climbing.program()
    rows = []
    t0 = time.perf_counter()
    for cars, escorts in (CLIMB_QUICK if args.quick else CLIMB_SIZES):
        rows.append(climb_row(cars, escorts, prog, args))
        print(f"[{time.perf_counter() - t0:6.1f} s] {3 * cars} cars, {escorts} escorts done", file=sys.stderr)
    write_outputs(climb_report(rows, args), rows, args)
    return 0


def write_outputs(text: str, runs: list, args) -> None:
    """The markdown report to ``--out`` (else stdout) and every run to ``--json`` when given."""
    if args.out:
        Path(args.out).write_text(text, encoding="utf-8")
    else:
        print(text)
    if args.json:
        Path(args.json).write_text(json.dumps(runs, indent=1), encoding="utf-8")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="CI size: few settings, 2 agents, 0.3 s limit")
    ap.add_argument("--agents", type=int, default=5, help="agent decisions per setting")
    ap.add_argument("--time-limit", type=float, default=10.0, help="seconds per reference run")
    ap.add_argument("--tau", type=int, default=10, help="sample size of the approximate algorithms (seed: 10)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scope", choices=["full", "motion"], default="full",
                    help="the car's whole ground program, or its motion actions only (reference algorithms)")
    ap.add_argument("--params", nargs="*", choices=PARAMS, default=list(PARAMS))
    ap.add_argument("--small", action="store_true",
                    help="the regime where the baseline finishes: 1 car of each colour, 3 lanes, length 20 "
                         "by default, each varied over 3 small values; implies --scope motion")
    ap.add_argument("--no-engine", action="store_true")
    ap.add_argument("--climb", action="store_true",
                    help="instances where W-A-M climbs levels: engine front vs W-A-M (highway.climbing)")
    ap.add_argument("--repeats", type=int, default=5, help="warm engine calls per --climb instance")
    ap.add_argument("--out", help="write the markdown report here (default: stdout)")
    ap.add_argument("--json", help="write every run as JSON here")
    ap.add_argument("--plot", help="write a PNG like Figure 4.3 here")
    args = ap.parse_args(argv)
    if args.climb:
        if args.quick:
            args.time_limit, args.repeats = min(args.time_limit, 0.5), min(args.repeats, 2)
        return run_climb(args)
    values = {p: H.TABLE_4_1[p] for p in args.params}
    args.defaults = dict(H.DEFAULTS)
    if args.small:
        args.scope = "motion"
        args.defaults = dict(SMALL_DEFAULTS)
        values = {p: SMALL_VALUES[p] for p in args.params}
    if args.quick:
        args.agents = min(args.agents, 2)
        args.time_limit = min(args.time_limit, 0.3)
        values = ({"red": (1, 2), "length": (20, 30)} if args.small
                  else {"red": (1, 10), "lanes": (6,), "length": (40, 80)})
        values = {p: v for p, v in values.items() if p in args.params}
    programs = (engine.load(H.OBJECTIVES), flipped_program()) if not args.no_engine else (None, None)
    settings = []
    t0 = time.perf_counter()
    for p, vs in values.items():
        for v in vs:
            settings.append(run_setting(p, v, args, programs))
            print(f"[{time.perf_counter() - t0:6.1f} s] {p} = {v} done", file=sys.stderr)
    write_outputs(report(settings, args), [vars(r) for s in settings for r in s.runs], args)
    if args.plot:
        plot(settings, args.plot, args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
