"""The engine is a library: it installs and runs without its consumers' packages, it names no
consumer, and consumers use only its public API (``engine.__all__``); docs/architecture.md."""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
from pathlib import Path

import engine

ROOT = Path(__file__).resolve().parents[1]
CONSUMERS = ("learning", "dews", "state", "highway")
HEAVY = ("torch", "sklearn", "pettingzoo", "pandas", "matplotlib")


ENGINE_WORK = """
import json, sys
import engine
from engine import cli

program = engine.load("norms/guardian.norms")
program.solve("norms/scenarios/figure_5_1.lp", mode="cas")
trade_off = engine.load("action a(x, K) for k(K).\\n"
                        "objective o1: maximize sum { K : done a(x, K) }.\\n"
                        "objective o2: maximize sum { 7 - K : done a(x, K) }.\\n"
                        "constraint one: never do a(x, K), do a(x, L), K != L.\\n")
assert trade_off.solve({"k": [[1], [2], [3], [4], [5], [6]]}, mode="poss", choose="centrality")["x"].poss
assert "scipy.cluster.vq" in sys.modules  # the k-means of --choose centrality really ran
for argv in (["--help"], ["norms", "check", "norms/guardian.norms"]):
    try:
        cli.main(argv)
    except SystemExit:
        pass
print(json.dumps(sorted(sys.modules)))
"""


def modules_after(code: str) -> set[str]:
    # -P: the repository root must not go on sys.path (its encodings/ shadows the standard library)
    result = subprocess.run([sys.executable, "-P", "-c", code], cwd=ROOT, capture_output=True, text=True,
                            timeout=300, check=True)
    return set(json.loads(result.stdout.splitlines()[-1]))


def test_the_engine_and_its_cli_import_no_consumer_dependency() -> None:
    loaded = modules_after(ENGINE_WORK)
    assert "engine.program" in loaded and "engine.pareto" in loaded  # the work above really ran
    assert not {m for m in loaded if m.split(".")[0] in HEAVY}


def test_help_lists_plugins_without_importing_them() -> None:
    loaded = modules_after("import json, sys\nfrom engine import cli\ntry:\n    cli.main(['--help'])\n"
                           "except SystemExit:\n    pass\nprint(json.dumps(sorted(sys.modules)))")
    assert {"learning.commands", "dews.commands", "highway.commands"} <= loaded  # the light records
    assert not {"learning.cli", "learning.env", "learning.demo", "dews.cli", "engine.program"} & loaded
    assert not {m for m in loaded if m.split(".")[0] in HEAVY}


def engine_imports(path: Path) -> set[str]:
    """Every engine module a file imports (``from engine import X`` counts as ``engine.X`` when X
    is a module, as ``engine`` when it is a public name)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "engine"}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module \
                and node.module.split(".")[0] == "engine":
            if node.module == "engine":
                found |= {"engine" if a.name in engine.__all__ else f"engine.{a.name}" for a in node.names}
            else:
                found.add(node.module)
    return found


def consumer_files() -> list[Path]:
    return sorted(p for c in CONSUMERS for p in (ROOT / c).rglob("*.py"))


def test_consumers_use_only_the_public_api() -> None:
    assert len(consumer_files()) > 20
    wrong = {}
    for path in consumer_files():
        relative = path.relative_to(ROOT).as_posix()
        private = engine_imports(path) - {"engine"}
        if private:
            wrong[relative] = sorted(private)
    assert not wrong, f"consumers importing engine internals (use engine.__all__): {wrong}"


def test_the_public_api_is_all_there() -> None:
    for name in engine.__all__:
        assert getattr(engine, name) is not None, name


# "learning.cli", "dews.cli:register", "norms.highway": a dotted module path or an entry-point
# value (a bare word such as "state" is just a word)
CONSUMER_PATH = re.compile(rf"^({'|'.join(CONSUMERS)}|norms(?=\.highway))((\.\w+)+(:\w+)?|:\w+)$")


def test_the_engine_names_no_consumer() -> None:
    """No import of a consumer, and no module path of one in a string (the old CLI imported
    ``"learning.cli"`` and friends by name)."""
    files = sorted((ROOT / "engine").rglob("*.py"))
    named = {}
    for path in files:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                names = [node.value]
            hits = [n for n in names if (CONSUMER_PATH.match(n) if isinstance(node, ast.Constant)
                                         else n.split(".")[0] in CONSUMERS)]
            if hits:
                named.setdefault(path.relative_to(ROOT).as_posix(), []).extend(hits)
    assert not named, f"engine modules naming a consumer: {named}"


def test_every_package_folder_ships():
    """A package folder missing from pyproject's list works in the editable install (the tests)
    and is absent from a real one (engine.vectorised was)."""
    import tomllib

    root = Path(__file__).resolve().parents[1]
    listed = set(tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {str(p.parent.relative_to(root)).replace("/", ".")
             for top in ("engine", "learning", "dews", "state", "highway", "norms")
             for p in (root / top).rglob("__init__.py")}
    assert found - listed == set()
