"""The core works without the optional extras; a face that needs one names it."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from vlaskills.extras import require_extra
from vlaskills.failures import BackendError

# a process in which `mcp` and `matplotlib` cannot be imported, as after `pip install vlaskills`
WITHOUT_EXTRAS = "import sys; sys.modules['mcp'] = None; sys.modules['matplotlib'] = None; "


def _run(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", WITHOUT_EXTRAS + code], capture_output=True, text=True, timeout=120
    )


def test_a_missing_extra_is_named_with_its_install_command():
    with pytest.raises(BackendError, match="needs the optional dependency 'no_such_sdk'") as info:
        require_extra("no_such_sdk", "mcp", "vlaskills serve (the MCP server)")
    assert [h.text for h in info.value.hints] == ["run: pip install 'vlaskills[mcp]'"]
    require_extra("numpy", "core", "anything")  # installed: no error


def test_the_core_commands_run_without_the_mcp_and_eval_extras():
    code = (
        "from vlaskills.cli import main; import vlaskills, json; "
        "vlaskills.find_object, vlaskills.run_skill, vlaskills.Perception(); "
        "status = main(['plugins', '--json']); "
        "loaded = [m for m, mod in sys.modules.items() if mod is not None "
        "and m.split('.')[0] in ('mcp', 'matplotlib')]; "
        "assert not loaded, loaded; "
        "sys.exit(status)"
    )
    proc = _run(code)
    assert proc.returncode == 0, proc.stderr
    listing = json.loads(proc.stdout)
    assert listing["ok"] is True and listing["result"]["problems"] == []


def test_serve_without_the_mcp_extra_says_which_extra_to_install():
    proc = _run("from vlaskills.cli import main; sys.exit(main(['serve']))")
    assert proc.returncode != 0
    assert "pip install 'vlaskills[mcp]'" in proc.stderr and "Traceback" not in proc.stderr
