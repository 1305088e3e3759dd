"""The command-line tools: ``train``, ``evaluate`` and the config-file registry."""
