"""What a fresh process loads: the simulator's core and `arboids --help` import only what they use
(`python -X importtime` shows the cost of the rest)."""

import json
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow  # each test starts an interpreter


def loaded_by(code: str, tmp_path) -> set[str]:
    """The top-level packages a fresh interpreter holds after running `code`."""
    listing = tmp_path / "modules.json"
    finish = f"import json, sys\nopen({str(listing)!r}, 'w').write(json.dumps(sorted(sys.modules)))\n"
    subprocess.run([sys.executable, "-c", code + "\n" + finish], check=True, timeout=300,
                   capture_output=True)
    return {name.partition(".")[0] for name in json.loads(listing.read_text())}


def test_the_array_core_loads_no_adapter_plotting_or_learning(tmp_path):
    loaded = loaded_by("import arboids.envs.core", tmp_path)
    assert "numba" in loaded  # the listing is the real one: the core's kernels need numba
    assert not loaded & {"pettingzoo", "gymnasium", "matplotlib", "torch", "ray"}


def test_the_help_of_the_command_line_loads_no_database_or_learning(tmp_path):
    loaded = loaded_by("import sys\nfrom arboids.cli import app\nsys.argv = ['arboids', '--help']\n"
                       "try:\n    app()\nexcept SystemExit as end:\n    assert end.code == 0\n",
                       tmp_path)
    assert "typer" in loaded
    assert not loaded & {"sqlalchemy", "alembic", "torch", "ray"}
