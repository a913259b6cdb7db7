"""The dashboard in a real headless Chromium (Debian's chromium and chromium-driver), served by
uvicorn on a loopback port: one browser and one server for the whole module."""

from __future__ import annotations

import os
import time

import httpx
import pytest
from dashboard_harness import PAGES, TOKEN, chromium, chromium_missing, serving

JOB_TIMEOUT_S = 240


@pytest.fixture(scope="module")
def base_url(app):
    with serving(app) as url:
        yield url


@pytest.fixture(scope="module")
def browser():
    reason = chromium_missing()
    if reason is not None:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(f"the browser tests must run in CI: {reason}")
        pytest.skip(reason)
    with chromium() as driver:
        driver.set_script_timeout(30)
        yield driver


def _open(browser, url: str) -> None:
    """Load a page and wait until its script has run (the jobs table's first refresh too)."""
    browser.get_log("browser")  # what earlier pages logged
    browser.get(url)
    _until(lambda: browser.execute_script("return document.readyState") == "complete")
    time.sleep(0.3)


def _until(condition, timeout_s: float = 15, every_s: float = 0.1):
    deadline = time.monotonic() + timeout_s
    while not (value := condition()):
        assert time.monotonic() < deadline, "timed out waiting"
        time.sleep(every_s)
    return value


def _errors(browser) -> list[dict]:
    return [entry for entry in browser.get_log("browser") if entry["level"] == "SEVERE"]


def _text(browser, selector: str) -> list[str]:
    return browser.execute_script(
        "return [...document.querySelectorAll(arguments[0])].map(e => e.textContent.trim())",
        selector)


def test_every_page_loads_without_console_errors(browser, base_url):
    for path in PAGES:
        _open(browser, base_url + path)
        assert _errors(browser) == [], path
        assert browser.title.endswith("ARBoids league"), path


def test_leaderboards_and_nash_view_equal_the_api(browser, base_url):
    api = httpx.get(f"{base_url}/ratings", params={"league": "demo", "nash": "true"}).json()
    _open(browser, f"{base_url}/ui/demo/ratings")
    for role in ("defender", "attacker"):
        table = f"#leaderboard-{role} tbody tr"
        assert _text(browser, f"{table} td:nth-child(2)") == [r["member"] for r in api[role]]
        assert _text(browser, f"{table} [data-field=mu-sigma]") == [
            f"{r['mu']:.2f} ± {r['sigma']:.2f}" for r in api[role]]
        assert _text(browser, f"{table} [data-field=ordinal]") == [
            f"{r['ordinal']:.2f}" for r in api[role]]
        if role == "defender":
            assert _text(browser, f"{table} [data-field=champion]") == [
                "champion" if r["champion"] else "" for r in api[role]]
        mixture, scores = api["nash"][f"{role}_mixture"], api["nash"][f"{role}_scores"]
        assert _text(browser, f"#nash-{role} tbody td:first-child") == list(mixture)
        assert _text(browser, f"#nash-{role} [data-field=weight]") == [
            f"{w:.3f}" for w in mixture.values()]
        assert _text(browser, f"#nash-{role} [data-field=score]") == [
            f"{scores[name]:+.3f}" for name in mixture]
    assert _text(browser, "[data-field=nash-value]") == [f"{api['nash']['value']:.1%}"]


def test_heatmap_cells_equal_the_api_with_their_counts_on_hover(browser, base_url):
    api = httpx.get(f"{base_url}/matrix", params={"league": "demo"}).json()
    _open(browser, f"{base_url}/ui/demo/matrix")
    shown = browser.execute_script("""
        return [...document.querySelectorAll("g.matrix-cell")].map(g => ({
            defender: g.dataset.defender, attacker: g.dataset.attacker,
            value: g.querySelector("text").textContent,
            hover: g.querySelector("title").textContent}))""")
    assert len(shown) == len(api["defenders"]) * len(api["attackers"]) == len(api["cells"])
    cells = {(c["defender"], c["attacker"]): c for c in api["cells"]}
    for cell in shown:
        expected = cells[cell["defender"], cell["attacker"]]
        assert cell["value"] == f"{expected['success_rate']:.0%}"
        for outcome in ("capture", "timeout", "breach", "collision", "passed"):
            assert f"{outcome} {expected[outcome]}" in cell["hover"]
        assert f"{expected['successes']} of {expected['episodes']} episodes" in cell["hover"]


def _submit(browser, form: str) -> str:
    """Submit `form` (a CSS selector) and wait for its answer line; returns that line."""
    browser.execute_script("document.querySelector(arguments[0]).requestSubmit()", form)
    return _until(lambda: (line := _text(browser, f"{form} .form-status")[0])
                  and line != "Sending…" and line)


def test_a_request_without_the_token_is_refused_and_the_page_says_so(browser, base_url):
    _open(browser, f"{base_url}/ui/tiny")
    browser.execute_script("sessionStorage.clear()")
    line = _submit(browser, "#resume-form")
    assert line.startswith("Refused (401): a bearer token is required")
    assert "Enter the API token" in line
    assert browser.find_element("id", "token-form").is_displayed()
    assert httpx.get(f"{base_url}/jobs", params={"league": "tiny"}).json() == []


def _fill(browser, form: str, values: dict[str, str]) -> None:
    """Keep the API token in the session and set the fields of `form` (a CSS selector)."""
    browser.execute_script("sessionStorage.setItem('arboids-api-token', arguments[0])", TOKEN)
    browser.execute_script("""
        const form = document.querySelector(arguments[0]);
        for (const [name, value] of Object.entries(arguments[1])) form.elements[name].value = value;""",
        form, values)


def test_an_ensemble_is_created_from_the_form(browser, base_url):
    _open(browser, f"{base_url}/ui/demo/pool")
    _fill(browser, "#ensemble-form", {"name": "from-the-form", "weights.apf": "3",
                                      "weights.attacker-p1-2000": "1"})
    assert _submit(browser, "#ensemble-form") == "Ensemble from-the-form created. Reload to use it"
    listed = httpx.get(f"{base_url}/ensembles", params={"league": "demo"}).json()
    assert {"name": "from-the-form", "mixture": {"apf": 0.75, "attacker-p1-2000": 0.25}} in listed


def test_the_probe_forms_checkpoints_reach_the_api(browser, base_url):
    _open(browser, f"{base_url}/ui/tiny")
    _fill(browser, "#exploit-form", {"steps": "100", "seeds": "2", "every": "200"})
    line = _submit(browser, "#exploit-form")
    assert line.startswith("Refused (422)") and "every" in line and "exceeds steps" in line, line
    assert httpx.get(f"{base_url}/jobs", params={"league": "tiny"}).json() == []


def test_a_job_launched_from_the_form_appears_and_its_progress_advances(browser, base_url):
    _open(browser, f"{base_url}/ui/tiny")
    browser.execute_script("sessionStorage.clear()")
    _open(browser, f"{base_url}/ui/tiny")
    token_form = browser.find_element("id", "token-form")
    token_form.find_element("name", "token").send_keys(TOKEN)
    token_form.find_element("tag name", "button").click()
    _until(lambda: browser.find_element("id", "token-kept").is_displayed())
    assert TOKEN not in browser.current_url  # kept in the session, never in a URL

    # Ten rounds of four episodes of the one cell (boids vs apf): progress in tenths.
    browser.execute_script("document.querySelector('#matrix-form [name=episodes]').value = 40")
    assert _submit(browser, "#matrix-form").startswith("Job ")
    [job] = httpx.get(f"{base_url}/jobs", params={"league": "tiny"}).json()
    row = f'#jobs tr[data-job="{job["id"]}"]'
    seen = []
    deadline = time.monotonic() + JOB_TIMEOUT_S
    while True:
        status, progress = _text(browser, f"{row} [data-field=status], {row} [data-field=progress]")
        if not seen or seen[-1] != (status, progress):
            seen.append((status, progress))
        if status in ("succeeded", "failed") or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    assert seen[-1] == ("succeeded", "100.0%"), seen
    fractions = [float(progress.rstrip("%")) for _, progress in seen]
    assert fractions == sorted(fractions) and fractions[0] < 100, seen
    assert _errors(browser) == []


def test_a_running_job_is_cancelled_from_its_row_with_the_token_only(browser, base_url):
    job = httpx.post(f"{base_url}/jobs", headers={"Authorization": f"Bearer {TOKEN}"},
                     json={"kind": "matrix", "league": "tiny", "episodes": 1_000_000}).json()
    row = f'#jobs tr[data-job="{job["id"]}"]'
    _open(browser, f"{base_url}/ui/tiny")
    _until(lambda: _text(browser, f"{row} [data-field=status]") == ["running"],
           timeout_s=JOB_TIMEOUT_S)

    def cancel() -> None:
        browser.find_element("css selector", f"{row} button.cancel").click()

    browser.execute_script("sessionStorage.clear()")
    cancel()
    refused = _until(lambda: browser.find_element("id", "jobs-refused").text)
    assert refused.startswith("Refused (401)") and "API token" in refused
    assert httpx.get(f"{base_url}/jobs/{job['id']}").json()["status"] == "running"

    browser.execute_script("sessionStorage.setItem('arboids-api-token', arguments[0])", TOKEN)
    cancel()
    # The row may say cancelled (a poll) before the DELETE answers: it waits for the worker.
    _until(lambda: _text(browser, f"{row} [data-field=status]") == ["cancelled"], timeout_s=30)
    _until(lambda: not browser.find_element("id", "jobs-refused").is_displayed(), timeout_s=30)
    assert not browser.find_element("css selector", f"{row} button.cancel").is_displayed()
    assert httpx.get(f"{base_url}/jobs/{job['id']}").json()["status"] == "cancelled"


def _episode_step(browser) -> int:
    """The step the episode page shows, from its clock ("step 12 of 165 · 2.4 s"); -1 while
    the episode is still on its way."""
    clock = browser.find_element("id", "episode-clock").text
    return int(clock.split()[1]) if clock.startswith("step ") else -1


def test_a_matrix_cell_plays_its_episode_on_the_canvas(browser, base_url):
    from selenium.webdriver.common.keys import Keys

    expected = httpx.get(f"{base_url}/leagues/demo/episode",
                         params={"defender": "boids", "attacker": "apf", "seed": 0}).json()
    _open(browser, f"{base_url}/ui/demo/matrix")
    browser.find_element(
        "css selector", 'g.matrix-cell[data-defender="boids"][data-attacker="apf"]').click()
    _until(lambda: browser.current_url.endswith("/ui/demo/episode/boids/apf?seed=0"))

    def frame() -> str:
        return browser.execute_script(
            "return document.getElementById('episode-canvas').toDataURL()")

    # It plays by itself: the step advances and the picture changes with it. The server plays
    # the episode first, which takes seconds on a busy host.
    _until(lambda: _episode_step(browser) >= 1, timeout_s=60)
    step, picture = _episode_step(browser), frame()
    _until(lambda: _episode_step(browser) > step and frame() != picture)
    outcome = browser.find_element("id", "episode-outcome")
    assert not outcome.is_displayed()

    play = browser.find_element("id", "episode-play")
    play.click()
    paused = _episode_step(browser)
    time.sleep(0.5)
    assert _episode_step(browser) == paused and play.text == "Play"

    # The slider's End key shows the last step, and with it how the episode ended.
    browser.find_element("id", "episode-step").send_keys(Keys.END)
    _until(outcome.is_displayed)
    steps = expected["steps"]
    assert _episode_step(browser) == steps
    assert outcome.text.startswith(
        f"{expected['outcome'].capitalize()} at step {steps} ({steps * 0.2:.1f} s")
    assert outcome.text.endswith("the attacker wins." if not expected["defenders_win"]
                                 else "the defenders win.")
    assert play.text == "Replay"
    play.click()
    _until(lambda: 1 <= _episode_step(browser) < steps and not outcome.is_displayed())
    assert _errors(browser) == []
