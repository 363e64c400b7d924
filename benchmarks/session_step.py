"""The clingo mask path per step: ``engine`` session ``which_cas`` on GUARDIAN episodes.

For 16, 32 and 64 BLUE drones (1:1 RED) on 64x64, episodes of masked-random play (no norms:
the moves only make the states) are recorded once; then a session of ``norms/guardian.norms``
(``Limits(max_ground_rules=None)``, as ``learning.masks`` makes it) answers ``which_cas`` for
every BLUE drone of every recorded state, in order, the CPU time (``time.process_time``, the
grounding thread included) of each call taken. What the clingo mask path of an env step asks.

With ``--baseline DIR`` (another checkout, e.g. ``git archive OLD | tar -x -C DIR``) the same
states go through that checkout's engine too, the two in alternation, each round in its own
process, so contention hits both; both must give the same answers (checked). Mean, sd and
95th percentile per step over all rounds; the load average is printed with the table.

    python benchmarks/session_step.py --baseline /tmp/old            # 3 rounds, 2 x 50 steps
    python benchmarks/session_step.py --quick                         # CI size
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NORMS = ROOT / "norms" / "guardian.norms"


def record(blues: list[int], episodes: int, steps: int, seed: int) -> list[dict]:
    """Per BLUE count, the states of ``episodes`` masked-random episodes (facts, BLUE ids)."""
    sys.path.insert(0, str(ROOT))
    import numpy as np

    import learning
    from learning.facts import state_facts

    out = []
    for blue in blues:
        states = []
        for episode in range(episodes):
            env = learning.parallel_env(grid=64, blue=blue, ratio="1:1", norms=None,
                                        seed=seed + episode, max_steps=steps)
            obs, _ = env.reset(seed=seed + episode)
            rng = np.random.default_rng(seed + episode)
            while env.agents:
                facts = state_facts(env.world)
                states.append({"facts": facts, "agents": [d for (d,) in facts["blue"]]})
                obs, *_ = env.step({a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"])))
                                    for a in env.agents})
        out.append({"blue": blue, "states": states})
    return out


def time_session(recorded: list[dict]) -> list[dict]:
    """In this process (the ``engine`` first on sys.path): per BLUE count, CPU ms of each
    session ``which_cas`` call and a digest of the answers."""
    import engine

    program = engine.load(str(NORMS))
    out = []
    for entry in recorded:
        session = program.session(engine.Limits(max_ground_rules=None))
        times, digest = [], hashlib.sha256()
        for state in entry["states"]:
            facts = {name: [tuple(row) for row in rows] for name, rows in state["facts"].items()}
            start = time.process_time()
            answer = session.which_cas(facts, agents=state["agents"])
            times.append(1000 * (time.process_time() - start))
            digest.update(json.dumps(answer, sort_keys=True).encode())
        out.append({"blue": entry["blue"], "ms": times, "digest": digest.hexdigest()})
    return out


def time_in(root: Path, states_file: Path) -> list[dict]:
    """``time_session`` with the engine of ``root``, in a child process."""
    code = ("import json, runpy, sys; sys.path.insert(0, sys.argv[1]); import engine; "
            "bench = runpy.run_path(sys.argv[2]); "
            "print(json.dumps(bench['time_session'](json.load(open(sys.argv[3])))))")
    done = subprocess.run([sys.executable, "-c", code, str(root), __file__, str(states_file)],
                          capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"session_step: the run with {root} failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def summary(samples: list[float]) -> tuple[float, float, float]:
    import numpy as np

    values = np.array(samples)
    return float(values.mean()), float(values.std()), float(np.percentile(values, 95))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="CI size: 16 BLUE, 1 x 5 steps, 1 round")
    parser.add_argument("--blue", type=int, nargs="+", default=[16, 32, 64])
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--steps", type=int, default=50, help="episode length cap")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--baseline", type=Path, default=None,
                        help="a checkout of older code whose engine is measured alongside")
    args = parser.parse_args(argv)
    if min(args.blue) < 1 or args.episodes < 1 or args.steps < 1 or args.rounds < 1:
        parser.error("--blue, --episodes, --steps and --rounds must be at least 1")
    if args.baseline is not None and not (args.baseline / "engine" / "session.py").is_file():
        parser.error(f"--baseline {args.baseline}: no engine/session.py there")
    if args.quick:
        args.blue, args.episodes, args.steps, args.rounds = [16], 1, 5, 1
    roots = ([("old", args.baseline)] if args.baseline is not None else []) + [("new", ROOT)]
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        states_file = Path(tmp) / "states.json"
        states_file.write_text(json.dumps(record(args.blue, args.episodes, args.steps, args.seed)))
        runs: dict[str, list[list[dict]]] = {label: [] for label, _ in roots}
        for _ in range(args.rounds):
            for label, root in roots:
                runs[label].append(time_in(root, states_file))
    for k, blue in enumerate(args.blue):
        if len({run[k]["digest"] for rounds in runs.values() for run in rounds}) != 1:
            raise SystemExit(f"session_step: the engines gave different answers at {blue} BLUE")
    print(f"CPU ms per which_cas step of a session (clingo mask path), 64x64, 1:1, guardian.norms, "
          f"{args.episodes} x {args.steps} masked-random steps, {args.rounds} rounds"
          + (", old and new in alternation" if args.baseline else "")
          + f"; load average {load_before[0]:.1f} before, {os.getloadavg()[0]:.1f} after")
    print()
    print("| BLUE | code | steps | mean ms | sd ms | p95 ms |")
    print("| ---: | --- | ---: | ---: | ---: | ---: |")
    for k, blue in enumerate(args.blue):
        for label, _ in roots:
            samples = [ms for run in runs[label] for ms in run[k]["ms"]]
            mean, sd, p95 = summary(samples)
            print(f"| {blue} | {label} | {len(samples)} | {mean:.2f} | {sd:.2f} | {p95:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
