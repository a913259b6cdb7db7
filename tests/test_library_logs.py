"""Quiet commands: the libraries' log lines go to a file, and a rate with no episode yet is '–'."""

import logging

import pytest

from arboids.library_logs import LIBRARY_LOGGERS, hold_library_logs, route_library_logs
from arboids.stats import rate_text


@pytest.fixture
def library_loggers():
    """Each library logger's handlers and propagation, put back after the test."""
    saved = {name: (list(logging.getLogger(name).handlers), logging.getLogger(name).propagate)
             for name in LIBRARY_LOGGERS}
    terminal = logging.StreamHandler()
    logging.getLogger("ray.rllib").addHandler(terminal)  # as RLlib sets itself up
    yield terminal
    for name, (handlers, propagate) in saved.items():
        logger = logging.getLogger(name)
        for handler in logger.handlers:
            if handler not in handlers:
                handler.close()
        logger.handlers, logger.propagate = handlers, propagate
    logging.captureWarnings(False)


def test_a_rate_without_finished_episodes_is_a_dash():
    assert rate_text(float("nan")) == "–"
    assert rate_text(0.0) == "0%"
    assert rate_text(0.855) == "86%"


def test_library_records_go_to_the_file_and_not_to_the_terminal(tmp_path, library_loggers):
    path = route_library_logs(tmp_path)
    assert library_loggers not in logging.getLogger("ray.rllib").handlers
    logging.getLogger("ray.rllib.algorithms.sac").warning("You are running SAC on the new API stack!")
    logging.getLogger("ray.tune.utils.util").warning("Install gputil for GPU system monitoring.")
    # RLlib logs its deprecations as records of its own loggers, as it does these.
    logging.getLogger("ray.rllib.core.rl_module.rl_module").warning(
        "DeprecationWarning: `RLModule(config=[RLModuleConfig object])` has been deprecated.")
    text = path.read_text()
    assert "new API stack" in text and "Install gputil" in text and "RLModule(config=" in text


def test_verbose_keeps_the_terminal_and_a_second_route_replaces_the_file(tmp_path,
                                                                         library_loggers):
    first = route_library_logs(tmp_path / "first", verbose=True)
    assert library_loggers in logging.getLogger("ray.rllib").handlers
    logging.getLogger("ray.rllib").warning("shown and kept")
    second = route_library_logs(tmp_path / "second")
    logging.getLogger("ray.rllib").warning("kept only")
    files = [h for h in logging.getLogger("ray.rllib").handlers if hasattr(h, "baseFilename")]
    assert [h.baseFilename for h in files] == [str(second)]
    assert first.read_text().count("\n") == 1 and "shown and kept" in first.read_text()
    assert "kept only" in second.read_text()


def test_records_held_before_the_file_exists_land_in_it(tmp_path, library_loggers):
    """`arboids league start` holds the records while it creates the league (RLlib warns as
    the league's starts load), then writes them to the league's file."""
    hold_library_logs()
    assert library_loggers not in logging.getLogger("ray.rllib").handlers  # off the terminal
    logging.getLogger("ray.rllib.core.rl_module.rl_module").warning("RLModule(config= is deprecated")
    assert not (tmp_path / "league").exists()
    path = route_library_logs(tmp_path / "league")
    logging.getLogger("ray.rllib").warning("after the route")
    lines = path.read_text().splitlines()
    assert len(lines) == 2 and "RLModule(config=" in lines[0] and "after the route" in lines[1]
    assert not [h for name in LIBRARY_LOGGERS for h in logging.getLogger(name).handlers
                if type(h).__name__ == "_Held"]
