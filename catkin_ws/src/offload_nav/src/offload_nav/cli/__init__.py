"""The command-line tools (``train``, ``evaluate``, ``sweep``, ``log2bag``, ``operator``) and what only
they use: the Ray cluster and the config-file registry."""
