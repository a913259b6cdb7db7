"""Schemathesis against the served OpenAPI document: for every operation, generated requests that
fit the document (positive) and that break it (negative), sent with a valid token, must be
answered as the document says: no 5xx, a listed status code, a body of the listed schema, bad data
refused, valid data accepted, each within `REQUEST_BUDGET_S`. The league is on SQLite and then on
PostgreSQL. Jobs only sleep (`idle_jobs`), so a valid generated job trains nothing. Run with -s to
see the case counts.

Cases are drawn with Hypothesis directly (schemathesis's pytest plugin does not run on this
pytest), a bounded number per operation, mode and backend.
"""

from __future__ import annotations

import time

import pytest
import schemathesis
from arboids.league.api import Settings, create_app
from hypothesis import HealthCheck, given, settings
from schemathesis import GenerationMode
from schemathesis.checks import positive_data_acceptance

EXAMPLES = 25  # per operation, mode and backend: bounded, the suite runs on two shared cores
# A request that starts work answers at once and leaves the work to its worker; the rest read or
# write a few rows. Generous for a loaded host, far below what loading the training stack takes.
REQUEST_BUDGET_S = 5.0
DOCUMENT = create_app(Settings(root="leagues", token="t" * 16)).openapi()
# (operation, mode): an operation with no parameter and no body has nothing to break.
CASES = [(f"{method.upper()} {path}", mode) for path, item in DOCUMENT["paths"].items()
         for method, operation in item.items() for mode in GenerationMode
         if mode is GenerationMode.POSITIVE or {"parameters", "requestBody"} & operation.keys()]
# A job body that fits the document may still be refused, as the document lists: 400 once a
# generated start job made the league ambiguous, 422 for rules JSON Schema cannot state
# (snapshot_every <= env_steps, agility low <= high, ...). Everywhere else valid data is taken:
# a name the league lacks is a 404 and one taken a 409, which schemathesis accepts.
STATE_DEPENDENT = {"POST /jobs"}
# Elsewhere a rule JSON Schema cannot state is excused alone: a 422 that names it.
UNSTATED_RULES = {"POST /evaluations": "low <= high"}  # a scripted attacker's parameter range


def _refused_by_an_unstated_rule(label: str, response) -> bool:
    rule = UNSTATED_RULES.get(label)
    return (rule is not None and response.status_code == 422
            and rule in response.json().get("message", ""))


@pytest.mark.parametrize("league", ["sqlite", "postgresql"], indirect=True)
@pytest.mark.parametrize("label, mode", CASES,
                         ids=[f"{label} {mode.value}" for label, mode in CASES])
def test_the_api_answers_as_its_openapi_document_says(app, auth, idle_jobs, label, mode):
    operation = schemathesis.openapi.from_asgi("/openapi.json", app).find_operation_by_label(label)
    cases = 0

    @given(case=operation.as_strategy(generation_mode=mode))
    @settings(max_examples=EXAMPLES, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    def answers(case) -> None:
        nonlocal cases
        cases += 1
        started = time.monotonic()
        response = case.call(headers=auth)
        took = time.monotonic() - started
        excused = label in STATE_DEPENDENT or _refused_by_an_unstated_rule(label, response)
        case.validate_response(response, headers=auth, excluded_checks=[
            positive_data_acceptance] if excused else None)
        assert took < REQUEST_BUDGET_S, f"{label} took {took:.1f} s: {case.body!r}"

    answers()
    print(f"{label} ({mode.value}): {cases} cases")
    assert cases > 0
