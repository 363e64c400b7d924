"""The studio's verdicts, Pareto front, registered views (learning's GUARDIAN map) and the tests
and diff panels, through Starlette's TestClient."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from starlette.testclient import TestClient

from engine.studio.app import create_app
from engine.studio.workspace import Workspace
from studio.helpers import MAP_STATE

RULES = "guardian.norms"
FIGURE_5_1 = "scenarios/figure_5_1.lp"
DR4 = 'norm dr4 "No friendly fire":\n    forbid fire_at_drone(D, E) when blue(D), blue(E), same_team(D, E).\n'


@pytest.fixture
def client(studio_folder: Path) -> TestClient:
    return TestClient(create_app(Workspace.open(studio_folder)))


def rules_text(client: TestClient, path: str = RULES) -> str:
    return client.get("/api/file", params={"path": path}).json()["text"]


def solve(client: TestClient, state: str = FIGURE_5_1, path: str = RULES, text: str | None = None, **extra) -> dict:
    answer = client.post("/api/solve", json={"path": path, "text": text or rules_text(client, path), "state": state,
                                             **extra})
    assert answer.status_code == 200, answer.text
    return answer.json()


# ---------------------------------------------------------------- verdicts


def test_verdicts_of_figure_5_1_agree_with_the_answer(client: TestClient) -> None:
    answer = solve(client)
    words = {agent: {v["action"]: v["verdict"] for v in listed} for agent, listed in answer["verdicts"].items()}
    assert words["b1"]["fire_at_drone(b1,b2)"] == "forbidden"  # norm 4
    assert words["b1"]["move_to(b1,right)"] == "impossible"  # B2's cell: move_blocked
    assert words["b1"]["move_to(b1,up)"] == "permitted"
    assert words["b2"]["execute_assigned_action(b2,move_to(b2,up))"] == "obliged"  # norm 3
    assert words["b2"]["fire_at_drone(b2,r1)"] == "not in any CAS"  # B2 must carry out the order
    for agent, result in answer["agents"].items():  # every word says what the answer says
        in_cas = {a for cas in result["cas"] for a in cas}
        for action, word in words[agent].items():
            assert (f"O {action}" in result["lss"]) == (word == "obliged")
            if word == "permitted":
                assert action in in_cas
            if word in ("impossible", "not in any CAS"):
                assert action not in in_cas


@pytest.mark.parametrize("action, verdict, cited", [
    ("fire_at_drone(b1,b2)", "forbidden", "dr4"),
    ("move_to(b1,right)", "impossible", "move_blocked(b1, 3, 4)"),
    ("execute_assigned_action(b2,move_to(b2,up))", "obliged", "dr3"),
    ("move_to(b1,up)", "permitted", "in a CAS"),
])
def test_an_action_is_explained_by_the_engine(client: TestClient, action: str, verdict: str, cited: str) -> None:
    answer = client.post("/api/explain", json={"path": RULES, "text": rules_text(client), "state": FIGURE_5_1,
                                               "action": action})
    assert answer.status_code == 200, answer.text
    assert answer.json()["verdict"] == verdict
    assert cited in " ".join(r["text"] for r in answer.json()["explanation"]["reasons"])


@pytest.mark.parametrize("action", ["", "move_to(", "b1", 7])
def test_a_bad_action_to_explain_is_refused(client: TestClient, action) -> None:
    answer = client.post("/api/explain", json={"path": RULES, "text": rules_text(client), "state": FIGURE_5_1,
                                               "action": action})
    assert answer.status_code == 422 and "action" in answer.json()["error"]


# ---------------------------------------------------------------- Pareto front


def test_the_pareto_front_and_the_chosen_poss(client: TestClient) -> None:
    pareto = solve(client, "tasks.lp", "tasks.norms")["pareto"]["a"]
    points = sorted(tuple(sorted(p["objectives"].items())) for p in pareto["front"])
    assert points == [(("fun", 0), ("money", 1)), (("fun", 1), ("money", 0))]
    assert tuple(sorted(pareto["poss"]["objectives"].items())) in points
    weighted = solve(client, "tasks.lp", "tasks.norms", choose="weighted:money=1")["pareto"]["a"]
    assert weighted["poss"]["objectives"] == {"money": 1, "fun": 0}
    assert "pareto" not in solve(client)  # guardian.norms declares no objective
    for choose in ("nonsense", 7):
        refused = client.post("/api/solve", json={"path": "tasks.norms", "text": rules_text(client, "tasks.norms"),
                                                  "state": "tasks.lp", "choose": choose})
        assert refused.status_code == 422 and "choose" in refused.json()["error"].lower(), refused.text


# ---------------------------------------------------------------- views


def test_learning_registers_the_map_without_importing_torch() -> None:
    script = ("import sys; from engine.plugins import discover_views; views = discover_views(); "
              "assert views['guardian_map'].title == 'GUARDIAN map'; "
              "assert not {'torch', 'pettingzoo', 'numpy', 'learning.masks'} & set(sys.modules)")
    subprocess.run([sys.executable, "-P", "-c", script], check=True, timeout=120)


def test_a_broken_or_incomplete_view_is_skipped_with_a_warning(monkeypatch, capsys) -> None:
    from importlib.metadata import EntryPoint

    from engine.plugins import VIEW_GROUP, discover_views

    points = [EntryPoint("not_a_view", "json", VIEW_GROUP), EntryPoint("map", "learning.studio_view", VIEW_GROUP),
              EntryPoint("gone", "no_such_module_for_the_studio", VIEW_GROUP)]
    monkeypatch.setattr("importlib.metadata.entry_points", lambda group: points if group == VIEW_GROUP else [])
    assert list(discover_views()) == ["map"]
    warned = capsys.readouterr().err
    assert "'not_a_view'" in warned and "is not a view (a title and applies/scene/detail)" in warned
    assert "'gone'" in warned and "does not load" in warned


def test_the_map_of_figure_5_1(client: TestClient) -> None:
    assert {"name": "guardian_map", "title": "GUARDIAN map"} in client.get("/api/views").json()["views"]
    answer = client.post("/api/view", json={"path": RULES, "text": rules_text(client), "state": MAP_STATE,
                                            "view": "guardian_map"})
    assert answer.status_code == 200, answer.text
    scene = answer.json()["scene"]
    assert (scene["rows"], scene["cols"]) == (5, 5) and len(scene["cells"]) == 25
    cells = {(c["row"], c["col"]): c for c in scene["cells"]}
    assert cells[(3, 3)]["value"] == 9.0 and "civilian" in cells[(3, 3)]["marks"]
    assert sum("civilian" in c["marks"] for c in scene["cells"]) == 7
    markers = {m["id"]: (m["kind"], m["row"], m["col"]) for m in scene["markers"]}
    assert markers == {"b1": ("blue", 3, 3), "b2": ("blue", 3, 4), "r1": ("red", 3, 3), "r2": ("red", 1, 5),
                       "c1": ("cctv", 4, 4)}


def mask(client: TestClient, text: str, drone: str = "b1", state: str = MAP_STATE) -> dict[str, tuple[bool, str]]:
    answer = client.post("/api/view", json={"path": RULES, "text": text, "state": state, "view": "guardian_map",
                                            "item": drone})
    assert answer.status_code == 200, answer.text
    return {row["label"]: (row["allowed"], row["why"]) for row in answer.json()["rows"]}


def test_a_drones_mask_and_an_edit_that_changes_it(client: TestClient) -> None:
    text = rules_text(client)
    shown = mask(client, text)
    assert {label for label, (allowed, _) in shown.items() if allowed} == {
        "no-op", "move up", "move down", "move left", "fire at drone r1"}  # the seed's CASs of B1
    assert "dr4" in shown["fire at drone b2"][1] and "move_blocked" in shown["move right"][1]
    assert "dr1" in shown["fire at own cell (3,3)"][1]
    without_dr4 = mask(client, text.replace(DR4, ""))
    assert without_dr4["fire at drone b2"][0] is True  # the rule set in the editor, not the saved one


def test_a_red_drone_an_unknown_view_and_a_state_it_does_not_draw(client: TestClient) -> None:
    body = {"path": RULES, "text": rules_text(client), "state": MAP_STATE}
    assert client.post("/api/view", json=body | {"view": "guardian_map", "item": "r1"}).status_code == 422
    assert client.post("/api/view", json=body | {"view": "nonesuch"}).status_code == 404
    other = client.post("/api/view", json=body | {"view": "guardian_map", "state": "tasks.lp"})
    assert other.status_code == 200 and other.json() == {"applies": False}


def test_a_saved_environment_state_draws_with_the_environments_masks(tmp_path: Path) -> None:
    """Differential: the map's mask of every BLUE drone is the environment's own action mask."""
    import learning
    from learning.cli import masked_random_episode

    env = learning.parallel_env(grid=10, blue=3, red=3, max_steps=1, seed=3, norms="norms/guardian.norms")
    saved = tmp_path / "state.lp"
    masked_random_episode(env, 3, save_state=saved)
    env.reset(seed=3)  # the same first step again: its masks
    env_masks = {a: m for a, m in env.action_masks().items()}
    cat, world = env.catalogue, env.world
    client = TestClient(create_app(Workspace.open(tmp_path)))
    text = Path("norms/guardian.norms").read_text(encoding="utf-8")
    scene = client.post("/api/view", json={"path": "g.norms", "text": text, "state": "state.lp",
                                           "view": "guardian_map"}).json()["scene"]
    assert (scene["rows"], scene["cols"]) == (10, 10)
    assert {m["kind"] for m in scene["markers"]} == {"blue", "red", "cctv"}
    for drone in (d for d in world.blue if d.alive):
        answer = client.post("/api/view", json={"path": "g.norms", "text": text, "state": "state.lp",
                                                "view": "guardian_map", "item": drone.id}).json()
        shown = {row["action"] or "noop" for row in answer["rows"] if row["allowed"]}
        terms = cat.terms(world, drone)
        expected = {"noop" if index == 0 else term for term, index in terms.items() if env_masks[drone.id][index]}
        expected |= {"noop"} if env_masks[drone.id][0] else set()  # entry 0: the empty CAS
        assert shown == expected, drone.id
        assert np.count_nonzero(env_masks[drone.id]) == len(shown)


# ---------------------------------------------------------------- tests and diff panels


def test_the_scenario_tests_pass_then_fail_when_a_norm_goes(client: TestClient) -> None:
    text = rules_text(client)
    passing = client.post("/api/tests", json={"path": RULES, "text": text}).json()
    assert passing["tests"] == ["guardian.test"] and passing["failed"] == 0 and passing["passed"] == 5
    failing = client.post("/api/tests", json={"path": RULES, "text": text.replace(DR4, "")}).json()
    assert [o["scenario"] for o in failing["outcomes"] if not o["passed"]] == ["figure_5_1"]
    broken = client.post("/api/tests", json={"path": RULES, "text": text + "\nnorm x: forbid nothing(.\n"}).json()
    assert broken["passed"] == 0 and all(o["error"] for o in broken["outcomes"])


def test_the_diff_lists_the_scenarios_whose_answers_changed_since_the_save(client: TestClient) -> None:
    text = rules_text(client)
    assert client.post("/api/diff", json={"path": RULES, "text": text}).status_code == 404  # no .bak yet
    assert client.post("/api/file", json={"path": RULES, "text": text}).json()["backup"] == "guardian.norms.bak"
    same = client.post("/api/diff", json={"path": RULES, "text": text}).json()
    assert same["changed"] == [] and same["scenarios"] == 5
    changed = client.post("/api/diff", json={"path": RULES, "text": text.replace(DR4, "")}).json()
    names = {c["scenario"] for c in changed["changed"]}
    # on Figure 5.1's state B1 may now fire at B2; where B1's link works it must fire at R1 either way
    assert names == {"figure_5_1", "b2_follows_hq", "r1_disarmed"}
    assert any("fire_at_drone(b1,b2)" in d for c in changed["changed"] for d in c["differences"])


# ---------------------------------------------------------------- the state, read once per request


@pytest.mark.parametrize("facts", [
    "",
    'label(a, "b1"). label(b, "x y"). label(c, "fire_at_drone(b1,r1)").',  # strings stay strings
    "p(f(g(1), -2), c). q. r(\"\\\\\", 2147483647).",
])
def test_the_state_read_once_is_the_file_as_the_engine_reads_it(studio_folder: Path, facts: str) -> None:
    from engine.facts import mapping_to_text, state_to_text

    figure = (studio_folder / FIGURE_5_1).read_text(encoding="utf-8")
    (studio_folder / "mixed.lp").write_text(figure + facts + "\n", encoding="utf-8")
    workspace = Workspace.open(studio_folder)
    program = workspace.program(RULES, (studio_folder / RULES).read_text(encoding="utf-8"), 10.0)
    mapping, symbols = workspace.state("mixed.lp", program)
    from_file = set(state_to_text(studio_folder / "mixed.lp").splitlines())
    assert set(mapping_to_text(mapping).splitlines()) == from_file == {f"{s}." for s in symbols}


def test_the_panels_stop_at_the_time_limit(studio_folder: Path) -> None:
    client = TestClient(create_app(Workspace.open(studio_folder), solve_seconds=1e-6))
    text = rules_text(client)
    tests = client.post("/api/tests", json={"path": RULES, "text": text}).json()
    assert tests["passed"] == 0 and all("time limit" in o["error"] for o in tests["outcomes"])
    body = {"path": RULES, "text": text, "state": MAP_STATE}
    for url, extra in (("/api/explain", {"action": "move_to(b1,up)"}), ("/api/view", {"view": "guardian_map",
                                                                                      "item": "b1"})):
        answer = client.post(url, json=body | extra)
        assert answer.status_code == 422 and "time limit" in answer.json()["error"], url


def test_a_state_changed_on_disk_is_read_again(client: TestClient, studio_folder: Path) -> None:
    state = studio_folder / "tasks_now.lp"
    state.write_text("agent(a). task(t1).\n", encoding="utf-8")
    first = solve(client, "tasks_now.lp", "tasks.norms")["verdicts"]["a"]
    state.write_text("agent(a). task(t1). task(t2).\n", encoding="utf-8")
    second = solve(client, "tasks_now.lp", "tasks.norms")["verdicts"]["a"]
    assert [v["action"] for v in first] == ["work(a,t1)"]
    assert [v["action"] for v in second] == ["work(a,t1)", "work(a,t2)"]


@pytest.mark.parametrize("change", [
    lambda facts: facts,
    lambda facts: facts.replace("move_blocked(b1,3,4).", ""),  # B1 may move right
    lambda facts: facts.replace("has_payload(b1).", ""),  # B1 cannot fire (IC2)
    lambda facts: facts + "\ncomm_consistent(b1).\n",  # norm 3 obliges B1 to follow HQ
])
def test_every_verdict_agrees_with_explain_why_not(studio_folder: Path, change) -> None:
    """Differential: the words come from the ground program and one solve; engine.explain's
    why_not reasons on its own (preconditions, norms, constraints) for each action of B1."""
    from engine import explain

    figure = (studio_folder / FIGURE_5_1).read_text(encoding="utf-8")
    (studio_folder / "variant.lp").write_text(change(figure), encoding="utf-8")
    client = TestClient(create_app(Workspace.open(studio_folder)))
    answer = solve(client, "variant.lp")
    workspace = Workspace.open(studio_folder)
    program = workspace.program(RULES, rules_text(client), 10.0)
    state, _ = workspace.state("variant.lp", program)
    for row in answer["verdicts"]["b1"]:
        found = explain.why_not(program, state, row["action"])
        kinds = [reason["kind"] for reason in found.reasons]
        if row["verdict"] == "permitted":
            assert found.holds, row
        elif row["verdict"] == "impossible":
            assert not found.holds and kinds[0] == "precondition", (row, kinds)
        elif row["verdict"] == "forbidden":
            assert not found.holds and "forbidden" in kinds, (row, kinds)
        elif row["verdict"] == "not in any CAS":
            assert not found.holds and not {"precondition", "forbidden", "not-an-action"} & set(kinds), (row, kinds)
