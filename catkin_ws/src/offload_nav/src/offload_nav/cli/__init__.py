"""The command-line tools (``train``, ``evaluate``, ``sweep``, ``log2bag``, ``operator``) and what only
they use: the Ray cluster and the config-file registry."""


def run_cli(main, prog: str, note: str = "") -> int:
    """``main()``'s exit status; Ctrl-C ends it with one line (``note``: what an interruption leaves) and
    the shell's 130 instead of a traceback."""
    import sys
    try:
        return main()
    except KeyboardInterrupt:
        print(f"\n{prog}: interrupted{': ' + note if note else ''}", file=sys.stderr)
        return 130
