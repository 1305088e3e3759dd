"""What the tests share and are not tests themselves: small worlds and toy envs, hand-written logs, the
datasets, memory and X-screen probes, the reliability records and the graph checks' helpers (fault
injection, a fake clock, the latency allowance). The tests import them as ``support.<module>``, with
the test folder on ``sys.path`` (pytest puts it there; the graph checks, run as scripts, do it themselves)."""
