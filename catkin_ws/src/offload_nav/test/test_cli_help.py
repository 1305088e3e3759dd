"""Every command-line flag has a help text, and ``--help`` prints a clean page: each script of scripts/
whose module parses with argparse (the CLIs of offload_nav.cli, and any node that does)."""
import argparse
import re
import subprocess
import sys
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1]
CHATTER = ("pybullet build time", "argv[0]=", "Traceback")


def script_modules() -> dict[str, str]:
    """script name -> the module whose main() it runs (``from offload_nav.X import main``)."""
    found = {}
    for script in sorted((PKG / "scripts").iterdir()):
        m = re.search(r"^from (offload_nav\.[\w.]+) import main$", script.read_text(), re.M)
        if m:
            found[script.name] = m.group(1)
    return found


def argparse_scripts() -> list[str]:
    import importlib.util
    names = []
    for script, module in script_modules().items():
        source = Path(importlib.util.find_spec(module).origin).read_text()
        if "argparse" in source:
            names.append(script)
    return names


SCRIPTS = argparse_scripts()


class Captured(Exception):
    def __init__(self, parser):
        super().__init__(parser.prog)
        self.parser = parser


def parser_of(script: str, monkeypatch) -> argparse.ArgumentParser:
    """The parser the script's main() builds, taken when it parses (nothing else of main runs)."""
    import importlib
    module = importlib.import_module(script_modules()[script])

    def capture(self, args=None, namespace=None):
        raise Captured(self)
    monkeypatch.setattr(argparse.ArgumentParser, "parse_known_args", capture)
    with pytest.raises(Captured) as got:
        module.main(["--help"])
    return got.value.parser


def undocumented(parser: argparse.ArgumentParser, where: str) -> list[str]:
    """The options and positionals of ``parser`` (and its sub-commands') without a help text."""
    missing = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                missing += undocumented(sub, f"{where} {name}")
            continue
        if action.help == argparse.SUPPRESS:
            continue
        if not (action.help or "").strip():
            missing.append(f"{where} {'/'.join(action.option_strings) or action.dest}")
    return missing


def test_the_argparse_scripts_are_found():
    # the CLIs of offload_nav.cli, at least: a broken discovery must not pass for "no flags lack help"
    assert {"train", "evaluate", "sweep", "log2bag", "operator"} <= set(SCRIPTS), SCRIPTS


@pytest.mark.parametrize("script", SCRIPTS)
def test_every_flag_has_a_help_text(script, monkeypatch):
    parser = parser_of(script, monkeypatch)
    assert len(parser._actions) > 1
    assert undocumented(parser, script) == []


def test_the_check_sees_a_flag_without_help():
    p = argparse.ArgumentParser(prog="x")
    p.add_argument("--good", help="documented")
    p.add_argument("--bare")
    p.add_argument("--blank", help=" ")
    p.add_argument("--hidden", help=argparse.SUPPRESS)
    sub = p.add_subparsers().add_parser("go")
    sub.add_argument("where")
    assert undocumented(p, "x") == ["x --bare", "x --blank", "x go where"]


@pytest.mark.parametrize("script", SCRIPTS)
def test_help_prints_the_page_and_nothing_else(script):
    proc = subprocess.run([sys.executable, str(PKG / "scripts" / script), "--help"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f"usage: {script}")
    assert proc.stderr == ""
    for line in CHATTER:
        assert line not in proc.stdout
