"""A plugin whose import fails, as a half-installed third-party package would."""

raise ImportError("acme_broken needs a library that is not installed")
