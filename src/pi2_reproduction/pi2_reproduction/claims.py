"""The paper's claims as data: each claim is its quote (verbatim from the paper's Results section),
its checks (functions over the measured rows) and, per case a check decides, the numbers it decided
on.  The report prints the quote, the verdict and those numbers, so its text cannot drift from the checks.

Rows: ``rows[(task, variant)]`` is a dict with at least ``final_over_optimum``, ``converged_at`` and
``within_1pct_at``; ``rises`` and ``success`` where a check needs them (a check whose fields some row
lacks is not made).  The same checks run on the pipeline's rows, on the in-process bench's, and on
every λ_init of the sweep.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .common import NAMES, PI2_FAMILY, fmt, order_key, upd
from .measure import RISE, SUCCESS_TOL

__all__ = ["TIE", "Case", "Check", "Claim", "CLAIMS", "CHECKS", "evaluate", "verdict", "lower"]

Rows = Mapping[tuple[str, str], Mapping[str, Any]]

#: final costs closer than this (as a fraction of J*) are a tie
TIE = 1e-4


@dataclass(frozen=True)
class Case:
    """One case a check decides: where (a task, or a task and variant), the outcome, the numbers."""

    label: str
    holds: bool | None  # None: a tie (closer than TIE)
    evidence: str


@dataclass(frozen=True)
class Check:
    key: str
    name: str
    cases: Callable[[Rows, Sequence[str]], list[Case]]
    needs: tuple[str, ...] = ()  # row fields every row must have (not None) for the check to be made

    def run(self, rows: Rows, tasks: Sequence[str]) -> list[Case]:
        if not rows or any(r.get(f) is None for r in rows.values() for f in self.needs):
            return []
        return self.cases(rows, tasks)


@dataclass(frozen=True)
class Claim:
    number: int
    quote: str  # verbatim from the paper (its Results section)
    checks: tuple[Check, ...]
    #: further measured context for the report (numbers from the rows, never a verdict of its own)
    notes: Callable[[Rows, Sequence[str], dict[str, list[Case]]], list[str]] | None = None


# -- helpers over the rows ---------------------------------------------------------------------------


def lower(a: float, b: float) -> bool | None:
    """a below b (final/J* values); None when they tie (closer than TIE)."""
    return None if abs(a - b) < TIE else a < b


def _have(rows: Rows, t: str, vs: Sequence[str]) -> bool:
    return all((t, v) in rows for v in vs)


def _fin(rows: Rows, t: str, v: str) -> float:
    return rows[(t, v)]["final_over_optimum"]


def _conv(rows: Rows, t: str, v: str) -> float:
    return order_key(rows[(t, v)]["converged_at"])


def _w1(rows: Rows, t: str, v: str) -> float:
    return order_key(rows[(t, v)]["within_1pct_at"])


def _discrete(tasks: Sequence[str]) -> list[str]:
    return [t for t in tasks if t.startswith("discrete")]


def _rhythmic(tasks: Sequence[str]) -> list[str]:
    return [t for t in tasks if t.startswith("rhythmic")]


def _word(holds: bool | None, yes: str, no: str) -> str:
    return yes if holds else "a tie" if holds is None else no


# -- the checks --------------------------------------------------------------------------------------


def _cma_lower_than_pibb(rows: Rows, tasks: Sequence[str]) -> list[Case]:
    out = []
    for t in tasks:
        if _have(rows, t, ("pi2-cma", "pibb")):
            a, b = _fin(rows, t, "pi2-cma"), _fin(rows, t, "pibb")
            h = lower(a, b)
            out.append(Case(t, h, f"final/J* PI²-CMA {a:.6f} vs PI^BB {b:.6f} — PI²-CMA {_word(h, 'lower', 'higher')}"))
    return out


def _cma_slower_than_pibb(rows: Rows, tasks: Sequence[str]) -> list[Case]:
    out = []
    for t in _discrete(tasks):
        if _have(rows, t, ("pi2-cma", "pibb")):
            r, b = rows[(t, "pi2-cma")], rows[(t, "pibb")]
            out.append(
                Case(
                    t,
                    _conv(rows, t, "pi2-cma") > _conv(rows, t, "pibb"),
                    f"convergence update PI²-CMA {upd(r['converged_at'])} vs PI^BB {upd(b['converged_at'])}; "
                    f"first within 1 % of J*: PI²-CMA {upd(r['within_1pct_at'])} vs PI^BB "
                    f"{upd(b['within_1pct_at'])}",
                )
            )
    return out


def _pibb_worst_rhythmic(rows: Rows, tasks: Sequence[str]) -> list[Case]:
    out = []
    for t in _rhythmic(tasks):
        if _have(rows, t, PI2_FAMILY):
            order = sorted(PI2_FAMILY, key=lambda v: _fin(rows, t, v))
            out.append(
                Case(
                    t,
                    order[-1] == "pibb",
                    f"PI^BB final/J* {_fin(rows, t, 'pibb'):.6f}, rank {order.index('pibb') + 1} of 4 "
                    f"(best first: {', '.join(f'{NAMES[v]} {_fin(rows, t, v):.6f}' for v in order)})",
                )
            )
    return out


def _pibb_oscillates_most(rows: Rows, tasks: Sequence[str]) -> list[Case]:
    out = []
    for t in _rhythmic(tasks):
        if _have(rows, t, PI2_FAMILY):
            n = {v: rows[(t, v)]["rises"] for v in PI2_FAMILY}
            out.append(
                Case(
                    t,
                    n["pibb"] > 0 and n["pibb"] == max(n.values()),
                    f"rises of more than {RISE:.0%}: " + ", ".join(f"{NAMES[v]} {n[v]}" for v in PI2_FAMILY),
                )
            )
    return out


def _gap(rows: Rows, t: str, cv: str) -> float:
    """The better final/J* of PI^BB and PI² over ``cv``'s."""
    return min(_fin(rows, t, "pibb"), _fin(rows, t, "pi2")) / _fin(rows, t, cv)


def _converges_no_later(cv: str):
    def cases(rows: Rows, tasks: Sequence[str]) -> list[Case]:
        out = []
        for t in tasks:
            if _have(rows, t, (cv, "pibb", "pi2")):
                c = {v: rows[(t, v)]["converged_at"] for v in (cv, "pibb", "pi2")}
                h = _conv(rows, t, cv) < math.inf and _conv(rows, t, cv) <= min(
                    _conv(rows, t, "pibb"), _conv(rows, t, "pi2")
                )
                out.append(
                    Case(
                        t,
                        h,
                        f"convergence update {NAMES[cv]} {upd(c[cv])} / PI^BB {upd(c['pibb'])} / PI² {upd(c['pi2'])}",
                    )
                )
        return out

    return cases


def _ends_lower(cv: str):
    def cases(rows: Rows, tasks: Sequence[str]) -> list[Case]:
        out = []
        for t in tasks:
            if _have(rows, t, (cv, "pibb", "pi2")):
                h = lower(_fin(rows, t, cv), min(_fin(rows, t, "pibb"), _fin(rows, t, "pi2")))
                out.append(
                    Case(
                        t,
                        h,
                        f"final/J* {NAMES[cv]} {_fin(rows, t, cv):.6f} / PI^BB "
                        f"{_fin(rows, t, 'pibb'):.6f} / PI² {_fin(rows, t, 'pi2'):.6f}",
                    )
                )
        return out

    return cases


def _gap_larger_rhythmic(cv: str):
    def cases(rows: Rows, tasks: Sequence[str]) -> list[Case]:
        ts = [t for t in tasks if _have(rows, t, (cv, "pibb", "pi2"))]
        gd = {t: _gap(rows, t, cv) for t in _discrete(ts)}
        gr = {t: _gap(rows, t, cv) for t in _rhythmic(ts)}
        if not (gd and gr):
            return []
        shown = ", ".join(f"{t} {g:.4f}" for t, g in {**gd, **gr}.items())
        return [
            Case(
                "rhythmic vs discrete",
                min(gr.values()) > max(gd.values()),
                f"gap = (the better final/J* of PI^BB and PI²) / {NAMES[cv]}'s: {shown}",
            )
        ]

    return cases


def _first(rows: Rows, t: str, key: Callable[[str], float]) -> str:
    """The variant of the four first by ``key`` (PI^BB-CMA wins a tie)."""
    return min(PI2_FAMILY, key=lambda v: (key(v), v != "pibb-cma"))


def _pibb_cma_converges_first(rows: Rows, tasks: Sequence[str]) -> list[Case]:
    out = []
    for t in tasks:
        if _have(rows, t, PI2_FAMILY):
            me = _conv(rows, t, "pibb-cma")
            h = me < math.inf and all(me <= _conv(rows, t, v) for v in PI2_FAMILY)
            f = _first(rows, t, lambda v, t=t: _conv(rows, t, v))
            mine = "" if f == "pibb-cma" else f"; PI^BB-CMA {upd(rows[(t, 'pibb-cma')]['converged_at'])}"
            out.append(Case(t, h, f"first to converge {NAMES[f]} ({upd(rows[(t, f)]['converged_at'])}){mine}"))
    return out


def _pibb_cma_ends_lowest(rows: Rows, tasks: Sequence[str]) -> list[Case]:
    out = []
    for t in tasks:
        if _have(rows, t, PI2_FAMILY):
            me = _fin(rows, t, "pibb-cma")
            h = lower(me, min(_fin(rows, t, v) for v in PI2_FAMILY if v != "pibb-cma"))
            f = _first(rows, t, lambda v, t=t: _fin(rows, t, v))
            out.append(
                Case(
                    t,
                    h,
                    f"lowest final cost {NAMES[f]} ({_fin(rows, t, f):.6f} J*)"
                    + ("" if f == "pibb-cma" else f"; PI^BB-CMA {me:.6f} J*"),
                )
            )
    return out


def _pibb_cma_first_within_1pct(rows: Rows, tasks: Sequence[str]) -> list[Case]:
    out = []
    for t in tasks:
        if _have(rows, t, PI2_FAMILY):
            me = _w1(rows, t, "pibb-cma")
            h = me < math.inf and all(me <= _w1(rows, t, v) for v in PI2_FAMILY)
            f = _first(rows, t, lambda v, t=t: _w1(rows, t, v))
            mine = "" if f == "pibb-cma" else f"; PI^BB-CMA {upd(rows[(t, 'pibb-cma')]['within_1pct_at'])}"
            out.append(Case(t, h, f"first within 1 % of J* {NAMES[f]} ({upd(rows[(t, f)]['within_1pct_at'])}){mine}"))
    return out


def constraint_text(row: Mapping[str, Any]) -> str:
    if row.get("via_point_distance") is not None:
        return f"via dist {row['via_point_distance']:.3g}"
    if row.get("limit_violation") is not None:
        return f"limit viol {row['limit_violation']:.3g}, extremum err {row['extremum_error']:.3g}"
    return "-"


def _learning_successful(rows: Rows, tasks: Sequence[str]) -> list[Case]:
    out = []
    for t in tasks:
        for v in PI2_FAMILY:
            if (t, v) in rows:
                r = rows[(t, v)]
                opt = r.get("optimum_constraints")
                ref = f" (θ*: {constraint_text(opt)})" if opt else ""
                out.append(Case(f"{t} {NAMES[v]}", bool(r["success"]), constraint_text(r) + ref))
    return out


# -- the notes (measured context) -------------------------------------------------------------------


def _notes_1(rows: Rows, tasks: Sequence[str], results: dict[str, list[Case]]) -> list[str]:
    if not results.get("1a") or all(c.holds for c in results["1a"]):
        return []
    ts = [t for t in tasks if _have(rows, t, ("pi2-cma", "pibb")) and "best_over_optimum" in rows[(t, "pi2-cma")]]
    if not ts:
        return []

    per = "; ".join(
        f"{t}: best {rows[(t, 'pi2-cma')]['best_over_optimum']:.4f} J* at update "
        f"{rows[(t, 'pi2-cma')]['best_at']}, final {_fin(rows, t, 'pi2-cma'):.4f} J*, final λ "
        f"{rows[(t, 'pi2-cma')]['final_exploration']:.3g} (floor "
        f"{fmt(rows[(t, 'pi2-cma')]['eigenvalue_floor'], '.3g')})"
        for t in ts
    )
    return [
        "PI²-CMA's cost falls fast at first (hence its early convergence by the paper's criteria, which are "
        "relative to c_0), then stalls above J*, while its exploration stays large instead of shrinking to its "
        f"floor (exploration figure): {per}. PI^BB's exploration decays geometrically."
    ]


def _notes_2(rows: Rows, tasks: Sequence[str], results: dict[str, list[Case]]) -> list[str]:
    tall = [t for t in tasks if _have(rows, t, PI2_FAMILY) and all("rebound" in rows[(t, v)] for v in PI2_FAMILY)]
    if not tall:
        return []
    out = [
        f"Per run: the number of updates (after update 10) at which the noiseless cost rises by more than "
        f"{RISE:.0%} / the largest climb of the cost above its best so far (c_u / min_{{v≤u}} c_v − 1):\n",
        "| task | " + " | ".join(NAMES[v] for v in PI2_FAMILY) + " |",
        "|---|" + "---:|" * len(PI2_FAMILY),
    ]
    for t in tall:
        out.append(
            f"| {t} | "
            + " | ".join(f"{rows[(t, v)]['rises']} / {rows[(t, v)]['rebound']:.3g}" for v in PI2_FAMILY)
            + " |"
        )
    return out


def _notes_3(rows: Rows, tasks: Sequence[str], results: dict[str, list[Case]]) -> list[str]:
    out = []
    for cv in ("pibb-cma", "pi2-cma"):
        ts = [t for t in tasks if _have(rows, t, (cv, "pibb", "pi2"))]
        r = results.get(f"3c:{cv}")
        if ts and r and r[0].holds:
            dev = max(abs(_gap(rows, t, cv) - 1) for t in ts)
            if dev < 0.01:
                out.append(
                    f"For {NAMES[cv]} the gap does grow on the rhythmic tasks, but it stays below {dev:.2%} of "
                    'the cost: hardly "significantly".'
                )
    return out


def _notes_4(rows: Rows, tasks: Sequence[str], results: dict[str, list[Case]]) -> list[str]:
    tc = [t for t in tasks if (t, "cma-es") in rows]
    if not tc:
        return []
    r = {t: rows[(t, "cma-es")] for t in tc}
    return [
        "Not in the paper's comparison, our CMA-ES baseline: final/J* "
        + ", ".join(f"{t} {r[t]['final_over_optimum']:.6f}" for t in tc)
        + "; converged at "
        + ", ".join(f"{t} {upd(r[t]['converged_at'])}" for t in tc)
        + "; first within 1 % of J* "
        + ", ".join(f"{t} {upd(r[t]['within_1pct_at'])}" for t in tc)
        + "."
    ]


def _notes_5(rows: Rows, tasks: Sequence[str], results: dict[str, list[Case]]) -> list[str]:
    mine = [r for k, r in rows.items() if k[1] in PI2_FAMILY]
    via = [r["via_point_distance"] for r in mine if r.get("via_point_distance") is not None]
    lim = [r["limit_violation"] for r in mine if r.get("limit_violation") is not None]
    ext = [r["extremum_error"] for r in mine if r.get("extremum_error") is not None]
    ext_opt = [
        r["optimum_constraints"]["extremum_error"]
        for r in mine
        if "extremum_error" in (r.get("optimum_constraints") or {})
    ]
    out = [
        "The exact optimum θ* of the cost does not meet the constraints exactly itself (the acceleration and θ "
        "terms pull against the 10^10 penalties), so a learned movement is judged against θ*'s own values: "
        f"via-point distance, or excursion beyond the limits and extremum error, at most {SUCCESS_TOL} (task "
        "units; the movements span 0.4–1) above θ*'s."
    ]
    parts = [
        f"every learned discrete movement passes within {max(via):.3g} of its via-point" if via else "",
        f"the rhythmic movements exceed their limits by at most {max(lim):.3g}" if lim else "",
        f"and miss the required extrema (q_max at phase 0, q_min at phase π) by {min(ext):.3g}–{max(ext):.3g}, "
        f"where θ* itself misses them by {min(ext_opt):.3g}: with our task values and weights, the cost's "
        "optimum does not have the full amplitude — a property of the task, not of the learners"
        if ext and ext_opt
        else "",
    ]
    if via or lim:
        out.append("")
        out.append("In absolute terms: " + "; ".join(p for p in parts if p) + ".")
    return out


# -- the claims ---------------------------------------------------------------------------------------


def _cma_checks(cv: str) -> tuple[Check, ...]:
    n = NAMES[cv]
    return (
        Check(f"3a:{cv}", f"{n} converges no later than PI^BB and PI²", _converges_no_later(cv)),
        Check(f"3b:{cv}", f"{n} ends lower than PI^BB and PI²", _ends_lower(cv)),
        Check(f"3c:{cv}", f"{n}'s gap to PI^BB/PI² larger on the rhythmic tasks", _gap_larger_rhythmic(cv)),
    )


CLAIMS: tuple[Claim, ...] = (
    Claim(
        1,
        "Looking only at PI^{BB} and PI^2 -CMA, we see that the latter achieves a lower cost in all cases, "
        "despite showing slower convergence speed in discrete problems.",
        (
            Check("1a", "PI²-CMA ends lower than PI^BB (all tasks)", _cma_lower_than_pibb),
            Check("1b", "PI²-CMA converges later than PI^BB (discrete tasks, paper's criteria)", _cma_slower_than_pibb),
        ),
        _notes_1,
    ),
    Claim(
        2,
        "Moreover, the PI^{BB} variant showed particularly poor results in rhythmic movement learning, which can "
        "be explained by the lack of specificity of the cost function (eq. 2 only imposes maximum and minimum "
        "values, regardless of movement shape), suggested by the large cost oscillations visible in the results.",
        (
            Check("2a", "PI^BB ends highest of the four (rhythmic tasks)", _pibb_worst_rhythmic),
            Check(
                "2b",
                "PI^BB's cost oscillates most of the four (rhythmic tasks)",
                _pibb_oscillates_most,
                needs=("rises",),
            ),
        ),
        _notes_2,
    ),
    Claim(
        3,
        "PI^{BB} -CMA and PI^2 -CMA, on the other hand, exhibit not only a very fast convergence, but also a "
        "lower cost in all cases, with the gap to both PI^{BB} and *vanilla* PI^2 increasing significantly in "
        "rhythmic movements.",
        _cma_checks("pibb-cma") + _cma_checks("pi2-cma"),
        _notes_3,
    ),
    Claim(
        4,
        "In addition, the proposed PI^{BB} -CMA algorithm outperforms all of the other variants of the PI^2 "
        "method in all the learning trials conducted, in terms of both convergence speed and final cost, which "
        "offers proof of the potential advantages of merging the two earlier variants of PI^2 .",
        (
            Check("4a", "PI^BB-CMA converges first of the four (paper's criteria)", _pibb_cma_converges_first),
            Check("4b", "PI^BB-CMA ends lowest of the four", _pibb_cma_ends_lowest),
            Check("4c", "PI^BB-CMA first within 1 % of J* of the four", _pibb_cma_first_within_1pct),
        ),
        _notes_4,
    ),
    Claim(
        5,
        "Overall, learning was successful in all learning problems, with trajectories being able to properly "
        "adjust their path to travel through the viapoint (discrete movements), and keeping the amplitude "
        "constraints (rhythmic movements).",
        (
            Check(
                "5",
                f"via-point passed / limits kept as closely as by θ* (+{SUCCESS_TOL}), every variant of the "
                "four, every task",
                _learning_successful,
                needs=("success",),
            ),
        ),
        _notes_5,
    ),
)

#: every check, in the report's order
CHECKS: tuple[Check, ...] = tuple(c for claim in CLAIMS for c in claim.checks)


def evaluate(rows: Rows, tasks: Sequence[str]) -> dict[str, list[Case]]:
    """Every check that can be made on ``rows``: key → its cases (checks not made are left out)."""
    out = {}
    for c in CHECKS:
        cases = c.run(rows, tasks)
        if cases:
            out[c.key] = cases
    return out


def verdict(cases: Sequence[Case]) -> str:
    """agrees / partly (n of m) / neither / does not agree; ties (holds None) are counted apart."""
    allv = [c.holds for c in cases]
    vals = [v for v in allv if v is not None]
    ties = len(allv) - len(vals)
    tie = f"; {ties} tie{'s' if ties > 1 else ''} within {TIE:g} J*" if ties else ""
    if not allv:
        return "**not measured** (runs missing)"
    if not vals:
        return f"**neither** (a tie within {TIE:g} J* in every case)"
    if all(vals) and not ties:
        return "**agrees**"
    if any(vals):  # a tie does not bear the claim out either
        return f"**partly** ({sum(vals)} of {len(allv)} cases{tie})"
    return "**does not agree**" + (f" (0 of {len(allv)} cases{tie})" if ties else "")


def plain(v: str) -> str:
    """A verdict without its markdown emphasis."""
    return v.replace("**", "")
