"""The studio's HTTP API through Starlette's TestClient: paths stay in the folder, bodies are
bounded, diagnostics land on the right line, Figure 5.1 solves as the seed says."""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path

import pytest
from starlette.testclient import TestClient

from engine.studio.app import create_app
from engine.studio.workspace import Workspace
from studio.helpers import BADLY_LAID_OUT

RULES = "guardian.norms"
FIGURE_5_1 = "scenarios/figure_5_1.lp"
BROKEN_LINE = 60  # a comment line of guardian.norms ("# Helpers for the effects below.")


@pytest.fixture
def client(studio_folder: Path) -> TestClient:
    return TestClient(create_app(Workspace.open(studio_folder), max_body_bytes=200_000))


def rules_text(client: TestClient) -> str:
    return client.get("/api/file", params={"path": RULES}).json()["text"]


def test_the_page_and_its_assets_are_served_locally(client: TestClient) -> None:
    page = client.get("/")
    assert page.status_code == 200 and "studio.js" in page.text
    assert "http" not in page.text.replace('lang="en"', "")  # no CDN: every asset is a local path
    assert client.get("/static/studio.js").status_code == 200


def test_the_folder_lists_rule_sets_and_states(client: TestClient) -> None:
    files = client.get("/api/files").json()["files"]
    assert RULES in files and FIGURE_5_1 in files and "outside.norms" not in files


@pytest.mark.parametrize("path", ["../outside.norms", "scenarios/../../outside.norms", "/etc/passwd",
                                  "..", "a\\..\\..\\outside.norms"])
def test_a_path_out_of_the_folder_is_refused(client: TestClient, path: str, outside_text: str) -> None:
    answer = client.get("/api/file", params={"path": path})
    assert answer.status_code == 403 and outside_text not in answer.text
    saved = client.post("/api/file", json={"path": path, "text": "x"})
    assert saved.status_code == 403


def test_a_symlink_out_of_the_folder_is_refused(client: TestClient, studio_folder: Path, outside_text: str) -> None:
    os.symlink(studio_folder.parent / "outside.norms", studio_folder / "link.norms")
    os.symlink(studio_folder.parent, studio_folder / "up")
    for path in ("link.norms", "up/outside.norms"):
        answer = client.get("/api/file", params={"path": path})
        assert answer.status_code == 403, path
        assert outside_text not in answer.text
    assert client.post("/api/file", json={"path": "link.norms", "text": "x"}).status_code == 403
    assert (studio_folder.parent / "outside.norms").read_text() == outside_text
    assert "link.norms" not in client.get("/api/files").json()["files"]


def test_a_missing_file_is_404(client: TestClient) -> None:
    assert client.get("/api/file", params={"path": "nothing.norms"}).status_code == 404


def test_a_body_over_the_limit_is_413(client: TestClient) -> None:
    big = {"path": RULES, "text": "# " + "x" * 300_000}
    assert client.post("/api/diagnostics", json=big).status_code == 413

    def chunks():  # no Content-Length: the server counts what arrives
        for _ in range(30):
            yield b"x" * 10_000

    assert client.post("/api/diagnostics", content=chunks(),
                       headers={"Content-Type": "application/json"}).status_code == 413


def test_a_file_over_the_size_bound_is_413(client: TestClient, studio_folder: Path) -> None:
    (studio_folder / "huge.norms").write_text("#" * 1_000_001)
    assert client.get("/api/file", params={"path": "huge.norms"}).status_code == 413


def test_a_body_that_is_not_a_json_object_is_422(client: TestClient) -> None:
    json_type = {"Content-Type": "application/json"}
    assert client.post("/api/diagnostics", content=b"[1, 2]", headers=json_type).status_code == 422
    assert client.post("/api/diagnostics", content=b"{nope", headers=json_type).status_code == 422
    assert client.post("/api/diagnostics", json={"path": RULES}).status_code == 422


def test_another_sites_page_cannot_save(client: TestClient, studio_folder: Path) -> None:
    """A cross-site form or text/plain post (no CORS preflight) and a rebound host name are refused."""
    before = (studio_folder / RULES).read_text()
    body = json.dumps({"path": RULES, "text": "# overwritten"})
    for kind in ("text/plain", "application/x-www-form-urlencoded", "multipart/form-data; boundary=x"):
        assert client.post("/api/file", content=body, headers={"Content-Type": kind}).status_code == 422
    rebound = client.post("/api/file", content=body, headers={"Content-Type": "application/json",
                                                               "Host": "attacker.example"})
    assert rebound.status_code == 400
    assert client.get("/api/files", headers={"Host": "attacker.example:8737"}).status_code == 400
    assert (studio_folder / RULES).read_text() == before


def test_a_syntax_error_is_reported_on_its_line(client: TestClient, with_syntax_error) -> None:
    broken = with_syntax_error(rules_text(client), BROKEN_LINE)
    found = client.post("/api/diagnostics", json={"path": RULES, "text": broken}).json()["diagnostics"]
    errors = [d for d in found if d["severity"] == "error"]
    assert [(d["code"], d["line"], d["file"]) for d in errors] == [("syntax", BROKEN_LINE, RULES)]
    assert errors[0]["column"] >= 1 and errors[0]["message"]


# the lines replaced are comment or blank lines, so each broken norm stands alone
@pytest.mark.parametrize("lines", [(BROKEN_LINE,), (12, BROKEN_LINE), (BROKEN_LINE, 120), (3, 96, 150)])
def test_the_quick_answer_marks_the_first_of_every_syntax_error(client: TestClient, with_syntax_error,
                                                                 lines: tuple[int, ...]) -> None:
    broken = rules_text(client)
    for line in lines:
        broken = with_syntax_error(broken, line)
    quick = client.post("/api/diagnostics", json={"path": RULES, "text": broken, "quick": True}).json()
    full = client.post("/api/diagnostics", json={"path": RULES, "text": broken}).json()
    assert quick["complete"] is False and full["complete"] is True
    assert [d["line"] for d in quick["diagnostics"]] == [lines[0]]
    assert sorted(d["line"] for d in full["diagnostics"] if d["severity"] == "error") == list(lines)
    clean = client.post("/api/diagnostics", json={"path": RULES, "text": rules_text(client), "quick": True}).json()
    assert clean["complete"] is True  # a text that parses gets its whole answer at once


def test_the_unchanged_rule_set_has_no_error(client: TestClient) -> None:
    found = client.post("/api/diagnostics", json={"path": RULES, "text": rules_text(client)}).json()["diagnostics"]
    assert not [d for d in found if d["severity"] == "error"]


def test_lint_findings_come_with_a_hint(client: TestClient) -> None:
    text = "action a(x).\nnorm n: forbid a(x) when p(X).\n"
    found = client.post("/api/diagnostics", json={"path": "new.norms", "text": text}).json()["diagnostics"]
    unused = [d for d in found if d["code"] == "unused-variable"]
    assert unused and unused[0]["line"] == 2 and unused[0]["hint"]


def test_figure_5_1_solves_as_the_seed_says(client: TestClient) -> None:
    answer = client.post("/api/solve", json={"path": RULES, "text": rules_text(client), "state": FIGURE_5_1})
    assert answer.status_code == 200
    b1 = answer.json()["agents"]["b1"]
    assert b1["feasible"] and len(b1["cas"]) == 7  # norms/guardian.test, scenario figure_5_1
    assert ["move_to(b1,up)"] in b1["cas"] and ["fire_at_drone(b1,r1)"] in b1["cas"]
    cited = b1["provenance"]["P fire_at_drone(b1,r1)"][0]
    assert cited["file"] == RULES and cited["bindings"]["E"] == "r1"


def test_the_solve_uses_the_editor_text_not_the_saved_file(client: TestClient) -> None:
    text = rules_text(client) + "\nnorm never_move: forbid move_to(D, Dir) when blue(D).\n"
    b1 = client.post("/api/solve", json={"path": RULES, "text": text, "state": FIGURE_5_1}).json()["agents"]["b1"]
    assert not any(a.startswith("move_to") for cas in b1["cas"] for a in cas)


def test_a_solve_past_the_time_limit_is_an_error_and_the_server_answers_on(studio_folder: Path) -> None:
    client = TestClient(create_app(Workspace.open(studio_folder), solve_seconds=1e-6))
    text = client.get("/api/file", params={"path": RULES}).json()["text"]
    answer = client.post("/api/solve", json={"path": RULES, "text": text, "state": FIGURE_5_1})
    assert answer.status_code == 422 and "time limit" in answer.json()["error"]
    assert client.get("/api/files").status_code == 200


def test_a_state_with_a_script_is_refused(client: TestClient, studio_folder: Path) -> None:
    (studio_folder / "evil.lp").write_text('#script (python)\nimport os\nos.system("touch pwned")\n#end.\n')
    answer = client.post("/api/solve", json={"path": RULES, "text": rules_text(client), "state": "evil.lp"})
    assert answer.status_code == 422 and "directive" in answer.json()["error"]
    assert not (studio_folder / "pwned").exists() and not Path("pwned").exists()


def test_a_state_written_in_the_page_solves_as_its_file_does(client: TestClient, studio_folder: Path) -> None:
    from_file = client.post("/api/solve", json={"path": RULES, "text": rules_text(client), "state": FIGURE_5_1})
    written = {"text": (studio_folder / FIGURE_5_1).read_text()}
    typed = client.post("/api/solve", json={"path": RULES, "text": rules_text(client), "state": written})
    assert typed.status_code == 200 and typed.json() == from_file.json()
    map_view = {"path": RULES, "text": rules_text(client), "state": written, "view": "guardian_map"}
    assert client.post("/api/view", json=map_view).status_code == 200


@pytest.mark.parametrize("state, words", [
    ({"text": '#script (python)\nimport os\nos.system("touch pwned")\n#end.\n'}, "written state:1"),
    ({"text": "position(b1, 3"}, "written state:1"),
    ({"text": 7}, "a written state is"),
    ({"text": "p(1).", "path": "../x.lp"}, "a written state is"),
])
def test_a_bad_written_state_is_refused_with_its_place(client: TestClient, studio_folder: Path, state, words) -> None:
    answer = client.post("/api/solve", json={"path": RULES, "text": rules_text(client), "state": state})
    assert answer.status_code == 422 and words in answer.json()["error"], answer.json()
    assert not (studio_folder / "pwned").exists() and not Path("pwned").exists()


def test_a_state_must_be_a_state_file(client: TestClient) -> None:
    answer = client.post("/api/solve", json={"path": RULES, "text": rules_text(client), "state": "guardian.test"})
    assert answer.status_code == 403


def test_save_keeps_the_previous_version(client: TestClient, studio_folder: Path) -> None:
    before = rules_text(client)
    saved = client.post("/api/file", json={"path": RULES, "text": before + "\n# edited\n"})
    assert saved.json() == {"saved": RULES, "backup": RULES + ".bak"}
    assert (studio_folder / (RULES + ".bak")).read_text() == before
    assert rules_text(client).endswith("# edited\n")
    assert not [p for p in studio_folder.iterdir() if p.name.endswith(".tmp")]


def test_save_writes_only_norm_files(client: TestClient) -> None:
    assert client.post("/api/file", json={"path": FIGURE_5_1, "text": "x."}).status_code == 403
    assert client.post("/api/file", json={"path": "nofolder/x.norms", "text": ""}).status_code == 404


class _SolveStarted(Workspace):
    """A workspace that says when a solve has begun (the test then asks for something else)."""

    started = threading.Event()

    def solve(self, *args, **kwargs):
        self.started.set()
        return super().solve(*args, **kwargs)


def test_other_requests_are_answered_during_a_long_solve(tmp_path: Path) -> None:
    (tmp_path / "many.lp").write_text(" ".join(f"k({i})." for i in range(120)))  # 1.7M ground rules
    text = "action a(x).\ndefine p(A, B, C) when k(A), k(B), k(C).\nnorm n: forbid a(x) when p(1, 2, 3).\n"
    workspace = _SolveStarted(tmp_path.resolve())
    with TestClient(create_app(workspace, solve_seconds=2.0)) as client:
        answers: list = []
        solving = threading.Thread(target=lambda: answers.append(client.post(
            "/api/solve", json={"path": "r.norms", "text": text, "state": "many.lp"})))
        solving.start()
        assert workspace.started.wait(60)
        assert client.get("/api/files").json()["files"] == ["many.lp"]
        assert solving.is_alive()  # the listing was answered while the solve still ran
        solving.join(120)
    assert answers[0].status_code == 422 and "time limit" in answers[0].json()["error"]


def test_an_include_out_of_the_folder_is_an_error_not_a_read(client: TestClient, outside_text: str) -> None:
    text = 'include "../outside.norms".\naction b(y).\n'
    found = client.post("/api/diagnostics", json={"path": "new.norms", "text": text}).json()["diagnostics"]
    assert [(d["severity"], d["line"]) for d in found if d["severity"] == "error"] == [("error", 1)]
    assert "outside" in found[0]["message"] and outside_text not in json.dumps(found)
    solved = client.post("/api/solve", json={"path": "new.norms", "text": text, "state": FIGURE_5_1})
    assert solved.status_code == 422 and "outside" in solved.json()["error"]


def test_format_gives_fmts_layout_and_is_idempotent(client: TestClient) -> None:
    from engine.fmt import format_text

    saved = rules_text(client)
    for text in (BADLY_LAID_OUT, rules_text(client)):
        first = client.post("/api/format", json={"path": RULES, "text": text})
        assert first.status_code == 200
        formatted = first.json()["text"]
        assert formatted == format_text(text, RULES) and first.json()["changed"] == (formatted != text)
        again = client.post("/api/format", json={"path": RULES, "text": formatted}).json()
        assert again == {"text": formatted, "changed": False}
    assert client.post("/api/format", json={"path": RULES, "text": BADLY_LAID_OUT}).json()["text"].startswith(
        'norm no_fire "No fire":\n    forbid fire(D) when blue(D), not armed(D).\n')
    assert rules_text(client) == saved  # formatting saves nothing


def test_format_refuses_a_text_that_does_not_parse_with_its_diagnostic(client: TestClient, with_syntax_error) -> None:
    broken = with_syntax_error(rules_text(client), BROKEN_LINE)
    answer = client.post("/api/format", json={"path": RULES, "text": broken})
    assert answer.status_code == 422 and answer.json()["error"]
    [diagnostic] = answer.json()["diagnostics"]
    assert (diagnostic["code"], diagnostic["severity"], diagnostic["file"], diagnostic["line"]) == \
        ("syntax", "error", RULES, BROKEN_LINE)
    assert diagnostic["column"] >= 1 and diagnostic["hint"]


def test_format_is_bounded_like_the_other_requests(client: TestClient) -> None:
    assert client.post("/api/format", json={"path": RULES, "text": "# " + "x" * 300_000}).status_code == 413
    assert client.post("/api/format", json={"path": "../outside.norms", "text": "fact a."}).status_code == 403
    assert client.post("/api/format", json={"path": RULES}).status_code == 422
