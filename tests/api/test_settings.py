"""The API token: from the environment, or a 0600 file generated once in the league root."""

from __future__ import annotations

import stat

import pytest
from arboids.league.web import TOKEN_ENV, TOKEN_FILE, Settings, settings_from_env
from pydantic import ValidationError


def test_a_token_file_is_generated_once_with_owner_only_permissions(tmp_path, monkeypatch):
    monkeypatch.delenv(TOKEN_ENV, raising=False)
    first, created = settings_from_env(tmp_path)
    assert created == tmp_path / TOKEN_FILE
    assert stat.S_IMODE(created.stat().st_mode) == 0o600
    again, created_again = settings_from_env(tmp_path)
    assert created_again is None
    assert again.token.get_secret_value() == first.token.get_secret_value()
    assert len(first.token.get_secret_value()) >= 32


def test_the_environment_token_wins_and_no_file_is_written(tmp_path, monkeypatch):
    monkeypatch.setenv(TOKEN_ENV, "from-the-environment-123")
    settings, created = settings_from_env(tmp_path)
    assert created is None and not (tmp_path / TOKEN_FILE).exists()
    assert settings.token.get_secret_value() == "from-the-environment-123"
    assert "from-the-environment" not in repr(settings)  # never printed by accident


def test_short_tokens_are_refused(tmp_path):
    with pytest.raises(ValidationError, match="token"):
        Settings(root=tmp_path, token="short")
