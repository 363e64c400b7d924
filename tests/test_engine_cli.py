"""The CLI contract: exit 0 when answered, 2 on bad input, JSON shapes as documented."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from engine.cli import main

NORMS = """action a(X) for p(X) requires q(X).
action b(X) for p(X).
norm n1 "must do a": oblige a(X) when p(X), r(X).
norm n2 "no b when r": forbid b(X) when r(X).
"""


@pytest.fixture()
def files(tmp_path):
    norms = tmp_path / "t.norms"
    norms.write_text(NORMS)
    state = tmp_path / "s.json"
    state.write_text(json.dumps({"p": [["x"], ["y"]], "q": [["x"]], "r": [["y"]]}))
    return norms, state


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_solve_json_contract(files, capsys):
    norms, state = files
    code, out, _ = run(capsys, "solve", norms, "--state", state, "--format", "json")
    data = json.loads(out)
    assert code == 4 and data["mode"] == "cas"  # answered, and agent y is infeasible
    x, y = data["agents"]["x"], data["agents"]["y"]
    assert set(x) >= {"feasible", "lss", "cas", "status_sets", "reason"}
    assert x["feasible"] and x["cas"] == [[], ["a(x)"], ["a(x)", "b(x)"], ["b(x)"]]
    assert not y["feasible"] and y["lss"] is None and "n1" in y["reason"]


def test_solve_text_output_names_the_norms(files, capsys):
    norms, state = files
    code, out, _ = run(capsys, "solve", norms, "--state", state, "--mode", "lss", "--agent", "y")
    assert code == 4 and "INFEASIBLE" in out and "must do a" in out


def test_lp_state_and_full_mode(files, capsys, tmp_path):
    norms, _ = files
    state = tmp_path / "s.lp"
    state.write_text("p(x). q(x).\n")
    code, out, _ = run(capsys, "solve", norms, "--state", state, "--mode", "full", "--format", "json")
    sets = json.loads(out)["agents"]["x"]["status_sets"]
    assert code == 0 and ["Do a(x)", "P a(x)"] in sets and [] in sets


def test_check_mode(files, capsys, tmp_path):
    norms, state = files
    status_set = tmp_path / "ss.txt"
    status_set.write_text("Do b(y)  # forbidden\nP b(y)\n")
    code, out, _ = run(capsys, "solve", norms, "--state", state, "--mode", "check", "--status-set", status_set,
                       "--format", "json")
    data = json.loads(out)
    assert code == 0 and data["mode"] == "check" and not data["feasible"]
    assert {v["condition"] for v in data["violations"]} == {6}


def test_param_override(tmp_path, capsys):
    norms = tmp_path / "p.norms"
    norms.write_text("param t = 5.\naction a(X) for v(X, V).\nnorm n: forbid a(X) when v(X, V), V > t.\n")
    state = tmp_path / "s.json"
    state.write_text('{"v": [["x", 7]]}')
    _, out, _ = run(capsys, "solve", norms, "--state", state, "--param", "t=9", "--format", "json")
    assert json.loads(out)["agents"]["x"]["cas"] == [[], ["a(x)"]]


@pytest.mark.parametrize("argv, needle", [
    (["solve", "{norms}", "--state", "{missing}"], "state file not found"),
    (["solve", "{norms}", "--state", "{state}", "--param", "oops"], "name=value"),
    (["solve", "{norms}", "--state", "{state}", "--param", "nope=1"], "unknown param"),
    (["solve", "{norms}", "--state", "{state}", "--mode", "check"], "--status-set"),
    (["norms", "check", "{broken}"], "error:"),
])
def test_bad_input_exits_2_with_a_message(files, capsys, tmp_path, argv, needle):
    norms, state = files
    broken = tmp_path / "broken.norms"
    broken.write_text("norm n: forbid a(X) when p(X)\n")
    fill = {"norms": norms, "state": state, "missing": tmp_path / "no.json", "broken": broken}
    code, _, err = run(capsys, *[a.format(**fill) for a in argv])
    assert code == 2 and needle in err and "Traceback" not in err


def test_argparse_errors_exit_2(files):
    norms, state = files
    with pytest.raises(SystemExit) as info:
        main(["solve", str(norms), "--state", str(state), "--limit", "0"])
    assert info.value.code == 2


def test_norms_check_and_compile(files, capsys):
    norms, _ = files
    code, out, _ = run(capsys, "norms", "check", norms, "--format", "json")
    assert code == 0 and json.loads(out)["counts"]["norms"] == 2
    code, out, _ = run(capsys, "norms", "compile", norms)
    assert code == 0 and "_fire(n1,X,o,a(X),(X,)) :- p(X), r(X), _solving(X)." in out


def test_python_dash_m_engine_and_console_script(files):
    norms, state = files
    result = subprocess.run([sys.executable, "-m", "engine", "solve", str(norms), "--state", str(state),
                             "--format", "json"], capture_output=True, text=True, check=False)
    assert result.returncode == 4 and json.loads(result.stdout)["agents"]["x"]["feasible"]  # y is infeasible


def test_demo_runs_the_shipped_scenario(capsys):
    code, out, _ = run(capsys, "demo")
    assert code == 0 and "agent b1" in out and "concurrent action sets" in out
    assert Path(__file__).parents[1].joinpath("norms", "guardian.norms").is_file()


# ---------------------------------------------------------------- plugin commands (engine/plugins.py)


def test_version(capsys):
    from importlib.metadata import version

    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0 and capsys.readouterr().out.strip() == f"guardian {version('guardian')}"


def test_help_lists_every_registered_command_with_its_help_line(capsys):
    from engine import plugins

    registered = plugins.discover()
    assert {"demo", "env", "dews", "highway"} <= set(registered)
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    for name, command in registered.items():
        assert command.help in " ".join(out.split()), name


@pytest.mark.parametrize("name", ["demo", "env", "dews", "highway"])
def test_each_registered_command_loads_its_full_parser(name, capsys):
    with pytest.raises(SystemExit) as stop:
        main([name, "--help"])
    assert stop.value.code == 0 and f"usage: guardian {name}" in capsys.readouterr().out


FAKE_COMMANDS = '''
from engine import Command

needs_extra = Command(help="needs a package that is not installed", register="fakeplugin.heavy:register",
                      extra="fancy")
broken = Command(help="its own module is missing", register="fakeplugin.gone:register", extra="fancy")
norms = Command(help="tries to take a built-in name", register="fakeplugin.heavy:register")
late = Command(help="imports its extra when it runs", register="fakeplugin.late:register", extra="fancy")
'''

LATE = '''
def run(args):
    import a_package_nobody_installed


def register(subparsers):
    subparsers.add_parser("late").set_defaults(run=run)
'''


@pytest.fixture()
def fake_plugin(tmp_path):
    """A real installed distribution (a dist-info folder on the path) with plugin commands."""
    package = tmp_path / "fakeplugin"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "commands.py").write_text(FAKE_COMMANDS)
    (package / "heavy.py").write_text("import a_package_nobody_installed\n")
    (package / "late.py").write_text(LATE)
    info = tmp_path / "fakeplugin-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: fakeplugin\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(
        "[guardian.commands]\nneeds-extra = fakeplugin.commands:needs_extra\n"
        "broken = fakeplugin.commands:broken\nnorms = fakeplugin.commands:norms\n"
        "late = fakeplugin.commands:late\n"
        "not-a-command = fakeplugin:__name__\n")
    return tmp_path


def guardian(path, *argv):
    env = {"PYTHONPATH": str(path), "PATH": "/usr/bin:/bin"}
    return subprocess.run([sys.executable, "-P", "-m", "engine", *argv], capture_output=True, text=True,
                          env=env, check=False)


def test_a_command_whose_extra_is_missing_says_which_extra(fake_plugin):
    result = guardian(fake_plugin, "needs-extra")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "guardian needs-extra needs the 'fancy' extra (pip install 'guardian[fancy]')" in result.stderr
    assert "a_package_nobody_installed" in result.stderr


def test_a_command_that_imports_its_extra_when_it_runs_says_which_extra(fake_plugin):
    result = guardian(fake_plugin, "late")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "guardian late needs the 'fancy' extra" in result.stderr


def test_a_plugin_missing_its_own_module_is_a_bug_not_an_extra(fake_plugin):
    result = guardian(fake_plugin, "broken")
    assert result.returncode != 0 and "ModuleNotFoundError: No module named 'fakeplugin.gone'" in result.stderr


def test_bad_plugins_do_not_break_help_or_builtins(fake_plugin):
    result = guardian(fake_plugin, "--help")
    assert result.returncode == 0 and "needs a package that is not installed" in result.stdout
    assert "tries to take a built-in name" not in result.stdout
    assert "'norms'" in result.stderr and "'not-a-command'" in result.stderr  # each warned about once
    shipped = Path(__file__).parents[1] / "norms" / "guardian.norms"
    assert guardian(fake_plugin, "norms", "check", str(shipped)).returncode == 0
