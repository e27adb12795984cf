"""The envelope every face answers with, and its contract version (docs/contract.md).

Built at the JSON edge (:mod:`vlaskills.jsonio`, where typed results become
JSON); this is where the faces take it from. A failure may carry a ``result``
too (a failed tree's outcome: its feedback and the candidates seen); faces add
their own keys after the standard ones (MCP: ``frame``).
"""

from __future__ import annotations

from ..jsonio import CONTRACT_VERSION, envelope, tree_envelope

__all__ = ["CONTRACT_VERSION", "envelope", "tree_envelope"]
