"""A failing tree answers with one envelope on the CLI and on MCP.

``vlaskills tree run --json`` (a real process) and the MCP ``run_tree`` tool (the
service in-process, the path the stdio and HTTP servers call) run the same spec on
the same image; both give ``{"ok": false, "skill": "run_tree", "result": <the tree's
outcome>, "failure", "contract_version"}`` with the same failure, and the outcome
keeps the behaviours' feedback (MCP adds its ``frame``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from vlaskills.mcp.service import SkillService
from vlaskills.mcp.trees import TreeBook, default_trees_dir
from vlaskills.serving import CONTRACT_VERSION, EXIT_FAILURE

TREE = "find_and_localize"


@pytest.mark.model
def test_cli_and_mcp_give_the_same_envelope_for_a_failing_tree(perception, samples: Path):
    image = str(samples / "astronaut.png")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "vlaskills",
            "tree",
            "run",
            str(default_trees_dir() / f"{TREE}.yaml"),
            "--image",
            image,
            "--query",
            "laptop",  # not in the photo: the find leaf fails
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=180,
        env=dict(os.environ),
    )
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    cli = json.loads(proc.stdout)
    service = SkillService(perception, trees=TreeBook(), image_root=samples)
    arguments = service.check("run_tree", {"tree": TREE, "query": "laptop", "image": image})
    mcp = service.call("run_tree", arguments)

    assert proc.returncode == EXIT_FAILURE
    assert set(mcp) - set(cli) == {"frame"} and set(cli) <= set(mcp)
    assert list(cli) == ["ok", "skill", "result", "failure", "contract_version"]
    assert cli["ok"] is mcp["ok"] is False and cli["skill"] == mcp["skill"] == "run_tree"
    assert cli["contract_version"] == mcp["contract_version"] == CONTRACT_VERSION
    assert cli["failure"] == mcp["failure"]
    assert cli["failure"]["evidence"].get("leaf"), cli["failure"]
    assert set(cli["result"]) == set(mcp["result"])
    assert cli["result"]["tree"] == TREE and cli["result"]["status"] == "FAILURE"
    assert cli["result"]["feedback"] == mcp["result"]["feedback"] != []
