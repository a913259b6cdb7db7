"""Error text that echoes a client's input is cleaned in linear time, off the event loop.

A pattern that backtracks quadratically on a long word held the whole server: one 32,000-letter
dict key took 18.9 s to answer and delayed every other request by as much.
"""

from __future__ import annotations

import json
import threading
import time

import pytest
from arboids.league.api.guard import MAX_BODY_BYTES
from arboids.league.errors import MAX_FIELD_CHARS, MAX_SUMMARY_CHARS, field_errors, redact

# Longest text a body can carry, in the shapes that hurt patterns over "scheme://user:pw@":
# one long word, many "://" with no "@", a colon after each, and many "?password=" starts.
SIZE = MAX_BODY_BYTES
WORST = {
    "one word": "a" * SIZE,
    "schemes without hosts": "a://" * (SIZE // 4),
    "users without passwords": "a://b:" * (SIZE // 6),
    "passwords without an at": "a://b:" + "c" * SIZE,
    "query passwords": "?password=" * (SIZE // 10),
    "word then url": "x" * SIZE + "postgresql://u:pw@h/db",
}


@pytest.mark.parametrize("text", WORST.values(), ids=WORST.keys())
def test_redaction_is_linear_on_the_worst_text_a_body_can_carry(text):
    started = time.perf_counter()
    redact(text, MAX_FIELD_CHARS)
    assert time.perf_counter() - started < 0.5


def test_passwords_are_masked_wherever_the_url_starts_and_before_the_cut():
    assert redact("see postgresql+psycopg://u:s3cret@h/db") == "see postgresql+psycopg://u:***@h/db"
    assert "s3cret" not in redact("x" * 5000 + "db://u:s3cret@h", 40)
    assert redact("host=h?password=s3cret&x=1") == "host=h?password=***&x=1"
    assert redact("http://host:8000/path") == "http://host:8000/path"  # a port is no password
    assert redact("postgresql://u:p@ss@localhost/db") == "postgresql://u:***@localhost/db"


def test_echoed_keys_and_messages_are_cut_to_a_bound():
    errors = field_errors([{"loc": ("body", "weights", "k" * 100_000), "msg": "m" * 100_000,
                            "type": "x"}])
    assert len(errors[0]["loc"][2]) == MAX_FIELD_CHARS and len(errors[0]["msg"]) < 1000


def test_a_megabyte_key_is_answered_at_once_and_does_not_hold_up_a_get(client, auth):
    key = "a" * (MAX_BODY_BYTES - 200)
    body = json.dumps({"name": "mix", "weights": {key: 1.0}})
    answer: dict = {}

    def post() -> None:
        started = time.perf_counter()
        answer["response"] = client.post("/ensembles", content=body, headers={
            **auth, "Content-Type": "application/json"})
        answer["seconds"] = time.perf_counter() - started

    poster = threading.Thread(target=post)
    poster.start()
    started = time.perf_counter()
    listing = client.get("/leagues")
    get_seconds = time.perf_counter() - started
    poster.join(timeout=30)
    assert listing.status_code == 200 and get_seconds < 1.0
    response = answer["response"]
    assert response.status_code == 422 and answer["seconds"] < 2.0
    assert len(response.text) < MAX_SUMMARY_CHARS * 3
