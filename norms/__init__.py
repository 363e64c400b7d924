"""Rule sets as legal experts edit them (``*.norms``), their scenario states, and the highway testbed."""
