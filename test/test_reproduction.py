"""The reproduction's steps (pi2_reproduction, scripts/reproduce_paper.py) without ROS:
the paper's claims as data on synthetic rows, the default output directory, the λ_init sweep on a
tiny configuration."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import os
from pathlib import Path

import pytest

from pi2_learner.learner import resolve_floor, resolve_relative_floor
from pi2_learner.variants import learner_settings
from pi2_reproduction import claims as C
from pi2_reproduction import report
from pi2_reproduction import sweep as sw
from pi2_reproduction.common import PI2_FAMILY, task_file
from pi2_reproduction.report import claims_section

ROOT = Path(__file__).resolve().parent.parent
TASKS = ["discrete_2d", "rhythmic_2d"]


def _script():
    spec = importlib.util.spec_from_file_location("reproduce_paper_under_test", ROOT / "scripts" / "reproduce_paper.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _rows(final=None, conv=None, w1=None, rises=None, success=True):
    """Rows where PI^BB-CMA is best in everything unless overridden: {(task, variant): value}."""
    base_final = {"pi2": 1.1, "pi2-cma": 1.05, "pibb": 1.01, "pibb-cma": 1.0}
    base_conv = {"pi2": 300, "pi2-cma": 80, "pibb": 200, "pibb-cma": 50}
    rows = {}
    for t in TASKS:
        for v in PI2_FAMILY:
            rows[(t, v)] = {
                "task": t,
                "variant": v,
                "final_over_optimum": base_final[v],
                "converged_at": base_conv[v],
                "within_1pct_at": base_conv[v] + 10,
                "rises": {"pibb": 7}.get(v, 1),
                "success": success,
            }
    for field, over in (
        ("final_over_optimum", final),
        ("converged_at", conv),
        ("within_1pct_at", w1),
        ("rises", rises),
    ):
        for k, val in (over or {}).items():
            rows[k][field] = val
    return rows


def _holds(results, key):
    return [c.holds for c in results[key]]


def test_claims_quotes_and_keys():
    keys = [c.key for c in C.CHECKS]
    assert len(keys) == len(set(keys))
    assert [c.number for c in C.CLAIMS] == [1, 2, 3, 4, 5]
    for claim in C.CLAIMS:  # full sentences of the paper, not paraphrases with ellipses
        assert claim.quote.endswith(".") and "[...]" not in claim.quote and len(claim.quote) > 80


def test_pibb_cma_best_everywhere_agrees():
    r = C.evaluate(_rows(), TASKS)
    for k in ("4a", "4b", "4c", "3a:pibb-cma", "3b:pibb-cma", "5"):
        assert C.verdict(r[k]) == "**agrees**", k
    # pi2-cma (1.05) ends above pibb (1.01): claim 1a fails on both tasks
    assert _holds(r, "1a") == [False, False] and C.verdict(r["1a"]) == "**does not agree**"
    # 1b: only the discrete task; pi2-cma converges (80) before pibb (200): fails
    assert [c.label for c in r["1b"]] == ["discrete_2d"] and _holds(r, "1b") == [False]


def test_a_claim_fails_where_it_must():
    # pi2 converges first on the rhythmic task only
    r = C.evaluate(_rows(conv={("rhythmic_2d", "pi2"): 10}), TASKS)
    assert _holds(r, "4a") == [True, False]
    assert C.verdict(r["4a"]) == "**partly** (1 of 2 cases)"
    assert "first to converge PI² (10); PI^BB-CMA 50" in r["4a"][1].evidence
    # a movement that misses its via-point: claim 5 partly
    rows = _rows()
    rows[("discrete_2d", "pibb")]["success"] = False
    r5 = C.evaluate(rows, TASKS)["5"]
    assert sum(c.holds is False for c in r5) == 1 and C.verdict(r5).startswith("**partly**")


def test_ties_are_neither():
    t = C.TIE / 2
    r = C.evaluate(_rows(final={(x, "pi2-cma"): 1.01 - t for x in TASKS}), TASKS)
    assert _holds(r, "1a") == [None, None]
    assert C.verdict(r["1a"]).startswith("**neither**")
    r = C.evaluate(_rows(final={("discrete_2d", "pi2-cma"): 1.0}), TASKS)  # lower on one task
    assert _holds(r, "1a") == [True, False]


def test_pibb_worst_and_oscillating_on_rhythmic():
    rows = _rows(final={("rhythmic_2d", "pibb"): 1.2})
    r = C.evaluate(rows, TASKS)
    assert [c.label for c in r["2a"]] == ["rhythmic_2d"] and _holds(r, "2a") == [True]
    assert _holds(r, "2b") == [True]
    r = C.evaluate(_rows(rises={("rhythmic_2d", "pi2"): 9}), TASKS)
    assert _holds(r, "2b") == [False]


def test_a_check_whose_fields_are_missing_is_not_made():
    rows = _rows()
    for row in rows.values():
        del row["rises"]
        row["success"] = None
    r = C.evaluate(rows, TASKS)
    assert "2b" not in r and "5" not in r and "4a" in r


def test_gap_larger_on_rhythmic():
    # the better of pibb and pi2 over pibb-cma: 1.01 on discrete; 1.2 on rhythmic
    r = C.evaluate(_rows(final={("rhythmic_2d", "pibb"): 1.2, ("rhythmic_2d", "pi2"): 1.3}), TASKS)
    assert _holds(r, "3c:pibb-cma") == [True]
    r = C.evaluate(_rows(final={("discrete_2d", "pibb"): 1.5, ("discrete_2d", "pi2"): 1.5}), TASKS)
    assert _holds(r, "3c:pibb-cma") == [False]


def test_report_text_is_the_checks():
    rows = _rows(final={("discrete_2d", "pi2-cma"): 1.004321})
    results = C.evaluate(rows, TASKS)
    text = "\n".join(claims_section(rows, TASKS, results))
    for claim in C.CLAIMS:
        assert f"> {claim.quote}" in text
    for c in C.CHECKS:
        if c.key in results:
            assert f"*{c.name}* — {C.verdict(results[c.key])}." in text
            for case in results[c.key]:
                assert f"- {case.label}: {case.evidence}" in text
    assert "final/J* PI²-CMA 1.004321 vs PI^BB 1.010000 — PI²-CMA lower — ✓" in text


def test_default_output_is_not_docs():
    mod = _script()
    args = mod.parse_args([])
    docs = (ROOT / "docs").resolve()
    assert docs not in args.out.parents and args.out != docs
    runs = Path(os.environ.get("PI2_RUNS_DIR") or ROOT / "runs")  # a checkout's runs/ (tests: a temp dir)
    assert runs.resolve() in args.out.parents and args.runs_dir == (runs / "reproduction").resolve()
    assert "docs/reproduction" in " ".join(mod.parser().format_help().split())  # --help says how to overwrite it
    assert mod.parse_args(["--out", str(ROOT / "docs" / "reproduction")]).out == docs / "reproduction"
    assert not args.lambda_sweep


def test_the_runs_domain_is_the_environments(monkeypatch):
    """--domain-base defaults to the ROS_DOMAIN_ID scripts/env.sh sets (lowered so that every job slot's
    id stays within 232), else 100; an explicit one is kept."""
    mod = _script()
    monkeypatch.setenv("ROS_DOMAIN_ID", "57")
    assert mod.parse_args([]).domain_base == 57 and mod.parse_args(["--domain-base", "9"]).domain_base == 9
    monkeypatch.setenv("ROS_DOMAIN_ID", "232")
    assert mod.parse_args(["--jobs", "3"]).domain_base == 230
    monkeypatch.delenv("ROS_DOMAIN_ID")
    assert mod.parse_args([]).domain_base == 100


@pytest.mark.parametrize(
    "bad", [["--sweep-lambdas", "0"], ["--sweep-workers", "0"], ["--sweep-floor", "x"], ["--variants", "pi3"]]
)
def test_bad_sweep_options_exit_2(bad, capsys):
    with pytest.raises(SystemExit) as e:
        _script().parse_args(bad)
    assert e.value.code == 2
    assert bad[0] in capsys.readouterr().err


def _task_copy(tmp_path, task: str, floor: float | None) -> str:
    """A copy of a paper task file without a floor of its own, or with ``eigenvalue_floor: floor``."""
    lines = [ln for ln in task_file(task).read_text().splitlines() if "eigenvalue_floor" not in ln]
    lam = next(ln for ln in lines if ln.strip().startswith("lambda_init:"))
    if floor is not None:
        lines.append(lam[: len(lam) - len(lam.lstrip())] + f"eigenvalue_floor: {floor}")
    path = tmp_path / f"{task}_{'floor' if floor is not None else 'nofloor'}.yaml"
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def test_floor_scaling_follows_the_task_file(tmp_path):
    own = _task_copy(tmp_path, "rhythmic_2d", 0.02)
    p = learner_settings(own)
    assert p["eigenvalue_floor"] == 0.02
    lam = float(p["lambda_init"])
    opts, _ = sw.learner_options(own, "pibb-cma", 10 * lam, "proportional")
    assert opts["eigenvalue_floor"] == pytest.approx(10 * 0.02)
    opts, _ = sw.learner_options(own, "pibb-cma", 10 * lam, "fixed")
    assert opts["eigenvalue_floor"] == 0.02
    assert "eigenvalue_floor" not in sw.learner_options(own, "pibb", 10 * lam, "fixed")[0]
    # a file without a floor: proportional leaves the learner's default, fixed pins it at the file's λ_init
    none = _task_copy(tmp_path, "discrete_2d", None)
    assert "eigenvalue_floor" not in sw.learner_options(none, "pi2-cma", 1.0, "proportional")[0]
    fixed = sw.learner_options(none, "pi2-cma", 1.0, "fixed")[0]["eigenvalue_floor"]
    assert fixed == resolve_floor(None, float(learner_settings(none)["lambda_init"]))


def test_sweep_step_tiny(tmp_path):
    cfg = sw.SweepConfig(
        tasks=("discrete_2d", "rhythmic_2d"),
        variants=("pi2", "pibb", "pibb-cma"),
        lambdas=(10.0, 1000.0),
        seeds=(1,),
        updates=4,
        workers=2,
    )
    data, fig, md = report.sweep_step(cfg, tmp_path)
    saved = json.loads((tmp_path / sw.SWEEP_JSON).read_text())
    assert saved["config"]["updates"] == 4 and len(saved["runs"]) == 2 * 3 * 2 == len(data["runs"])
    assert {(r["task"], r["variant"], r["lambda_init"]) for r in saved["runs"]} == {
        (t, v, x) for t in cfg.tasks for v in cfg.variants for x in cfg.lambdas
    }
    for r in saved["runs"]:
        assert len(r) > 10 and r["updates"] == 4 and r["final_over_optimum"] >= 1.0 - 1e-9
        if r["variant"] == "pibb-cma":  # the floors used, as the learner resolves them
            assert r["eigenvalue_floor"] == resolve_floor(r["options"].get("eigenvalue_floor"), r["lambda_init"])
            assert r["eigenvalue_floor_relative"] == resolve_relative_floor(
                r["options"].get("eigenvalue_floor_relative")
            )
    floors = {(r["task"], r["lambda_init"]): r["eigenvalue_floor"] for r in saved["runs"] if "eigenvalue_floor" in r}
    for t in cfg.tasks:  # proportional: ×100 in λ_init gives ×100 in the floor
        assert floors[(t, 1000.0)] == pytest.approx(100 * floors[(t, 10.0)])
    assert fig.exists() and fig.stat().st_size > 1000 and fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = md.read_text()
    assert "| variant | λ_init | discrete_2d | rhythmic_2d |" in text and "| PI^BB-CMA | 1000 |" in text
    assert "holds at λ_init" in text
    by = sw.claims_by_lambda(data)
    assert set(by) == {10.0, 1000.0}
    # the same checks as the pipeline's, on each λ_init's rows
    assert by[10.0]["3a:pibb-cma"] == [
        C.Case(f"seed 1 {c.label}", c.holds, c.evidence)
        for c in C.evaluate(sw.rows_at(data["runs"], 10.0, 1), list(cfg.tasks))["3a:pibb-cma"]
    ]
    # reuse: nothing is run again, the numbers stay
    again = sw.run_sweep(cfg, tmp_path, reuse=True)
    assert again["reused"] == len(saved["runs"])
    assert [r["final_cost"] for r in again["runs"]] == [r["final_cost"] for r in saved["runs"]]


def test_slow_variant_runs_fewer_seeds():
    cfg = sw.SweepConfig(
        tasks=("discrete_2d",), variants=("pi2", "pibb"), lambdas=(10.0,), seeds=(1, 2, 3), updates=5, slow_seeds=1
    )
    seeds = lambda c, v: sorted(j.seed for j in sw.sweep_jobs(c) if j.variant == v)  # noqa: E731
    assert seeds(cfg, "pi2") == [1] and seeds(cfg, "pibb") == [1, 2, 3]
    every = dataclasses.replace(cfg, slow_seeds=None)
    assert seeds(every, "pi2") == [1, 2, 3]
    with pytest.raises(ValueError, match="pi2"):
        dataclasses.replace(cfg, slow_seeds=0).check()


def test_sweep_claims_use_the_seeds_each_check_can_use():
    runs = []
    for seed in (1, 2):
        for (_t, v), row in _rows().items():
            if v == "pi2" and seed == 2:
                continue  # the slow variant ran seed 1 only
            runs.append({**row, "lambda_init": 10.0, "seed": seed})
    by = sw.claims_by_lambda({"runs": runs})[10.0]
    assert [c.label for c in by["1a"]] == [f"seed {s} {t}" for s in (1, 2) for t in TASKS]  # no pi2 in it
    assert [c.label for c in by["4a"]] == [f"seed 1 {t}" for t in TASKS]  # needs all four: seed 1 only
    assert C.verdict(by["4a"]) == "**agrees**"


def test_bad_pi2_seeds_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        _script().parse_args(["--sweep-pi2-seeds", "some"])
    assert e.value.code == 2 and "--sweep-pi2-seeds" in capsys.readouterr().err
    assert _script().parse_args(["--sweep-pi2-seeds", "all"]).sweep_pi2_seeds == "all"
