"""Model conversions run at `vlaskills models pull` time (never at run time)."""
