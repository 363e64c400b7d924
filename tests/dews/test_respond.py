"""Adapter from DEWS's assessment to the response norms, solved by the engine."""

from dews.respond import Operator, assessment_facts, feasible_responses, threat_level

OPS = [Operator("police1", "police", jammer=True, interceptor=True), Operator("city1", "municipality")]


def test_levels_and_facts():
    assert [threat_level(p) for p in (0.1, 0.3, 0.5, 0.99)] == ["low", "medium", "high", "high"]
    f = assessment_facts("SIM-7", 0.83, OPS)
    assert f["threat_level"] == [["sim_7", "high"]] and f["threat_score"] == [["sim_7", 83]]
    assert f["jammer"] == [["police1"]] and f["role"][1] == ["city1", "municipality"]


def test_who_may_do_what_when():
    low = feasible_responses("d1", 0.1, OPS)
    assert all(not any(a.startswith(("alert", "jam", "intercept")) for c in r["cas"] for a in c) for r in low.values())
    high = feasible_responses("d1", 0.9, OPS)
    police = high["police1"]["cas"]
    assert all("alert(police1,d1)" in c and "track(police1,d1)" in c for c in police)  # obligations
    assert any("intercept(police1,d1)" in c for c in police) and any("jam(police1,d1)" in c for c in police)
    assert not any(a.startswith(("jam", "intercept")) for c in high["city1"]["cas"] for a in c)
    mid = feasible_responses("d1", 0.7, OPS)  # high level but score 70 < 80: no interception
    assert not any("intercept(police1,d1)" in c for c in mid["police1"]["cas"])
    crowd = feasible_responses("d1", 0.9, OPS, over_crowd=True)
    assert not any("jam(police1,d1)" in c for c in crowd["police1"]["cas"])
