"""The user docs hold together: README.md, CHANGELOG.md and docs/*.md link only to files (and headings)
that exist, their `rosrun offload_nav X` and `roslaunch offload_nav F` commands name a script and a
launch file of this package, the README stays short and keeps the two commands the CI greps for, and
no page carries issue numbers. No ROS needed."""
import re
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1]
REPO = PKG.parents[2]                     # offload_nav/ -> src/ -> catkin_ws/ -> the clone
README_MAX_LINES = 200
README_COMMANDS = ("make demo", "make test")      # .ci/run and the CI checks grep for these literally

FENCE = re.compile(r"^(```|~~~).*?^\1[ \t]*$", re.M | re.S)
INLINE_CODE = re.compile(r"(`+)(.+?)\1", re.S)
LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+[\"'(].*?[\"')])?\s*\)")
REFERENCE = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+.*)?$", re.M)
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$", re.M)
SCHEME = re.compile(r"^[a-z][a-z0-9+.-]*:", re.I)
ISSUE = re.compile(r"issue\s*#?\s*[0-9]+", re.I)


def doc_files() -> list[Path]:
    return [REPO / "README.md", REPO / "CHANGELOG.md"] + sorted((REPO / "docs").glob("*.md"))


def prose(text: str) -> str:
    """The text outside code: fenced blocks and inline code hold examples, not links."""
    return INLINE_CODE.sub("", FENCE.sub("", text))


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped (but - and _), spaces to -."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)          # a link in a heading: its text
    text = text.replace("`", "").strip().lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Every heading's anchor in ``path``, with GitHub's -1, -2, ... for repeated headings."""
    seen: dict[str, int] = {}
    out = set()
    for _, title in HEADING.findall(FENCE.sub("", path.read_text(encoding="utf-8"))):
        base = slug(title)
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return out


def broken_links(path: Path) -> list[str]:
    """The relative links and images of ``path`` whose file (or heading) does not exist, as messages."""
    text = prose(path.read_text(encoding="utf-8"))
    problems = []
    for target in LINK.findall(text) + REFERENCE.findall(text):
        if SCHEME.match(target) or target.startswith("//"):
            continue                                        # http(s), mailto: not checked offline
        file_part, _, anchor = target.partition("#")
        dest = (path.parent / file_part).resolve() if file_part else path
        if not dest.exists():
            problems.append(f"{path.name}: link to {target}: {dest} does not exist")
        elif anchor and dest.suffix == ".md" and anchor.lower() not in anchors(dest):
            problems.append(f"{path.name}: link to {target}: no heading #{anchor} in {dest.name}")
    return problems


def code_lines(text: str) -> list[str]:
    """Command lines: the lines of fenced blocks and the inline code spans."""
    lines = []
    for block in FENCE.finditer(text):
        lines += block.group(0).splitlines()[1:-1]
    lines += [m.group(2) for m in INLINE_CODE.finditer(FENCE.sub("", text))]
    return lines


def package_commands(line: str, tool: str) -> list[str]:
    """The names given to ``tool offload_nav NAME`` in a line (options before the package skipped)."""
    words = line.replace(";", " ").replace("&&", " ").split()
    names = []
    for i, word in enumerate(words):
        if word != tool:
            continue
        j = i + 1
        while j < len(words) and words[j].startswith("-"):
            j += 2 if words[j] in ("-p", "--port") else 1
        if j + 1 < len(words) and words[j] == "offload_nav":
            names.append(words[j + 1])
    return names


def unknown_commands(path: Path) -> list[str]:
    """`rosrun offload_nav X` without scripts/X, `roslaunch offload_nav F` without launch/F."""
    problems = []
    for line in code_lines(path.read_text(encoding="utf-8")):
        for name in package_commands(line, "rosrun"):
            if not name.startswith("<") and not (PKG / "scripts" / name).is_file():
                problems.append(f"{path.name}: `rosrun offload_nav {name}`: no scripts/{name}")
        for name in package_commands(line, "roslaunch"):
            if not name.startswith("<") and not (PKG / "launch" / name).is_file():
                problems.append(f"{path.name}: `roslaunch offload_nav {name}`: no launch/{name}")
    return problems


def test_the_pages_exist():
    names = {p.name for p in doc_files() if p.is_file()}
    assert {"README.md", "CHANGELOG.md"} <= names, names
    assert len(names) > 2, "no docs/*.md"


def test_readme_is_short_and_keeps_the_ci_commands():
    text = (REPO / "README.md").read_text(encoding="utf-8")
    lines = text.count("\n") + (not text.endswith("\n"))
    assert lines <= README_MAX_LINES, f"README.md has {lines} lines (at most {README_MAX_LINES}): move depth to docs/"
    for command in README_COMMANDS:
        assert command in text, f"README.md lost `{command}`"


@pytest.mark.parametrize("page", doc_files(), ids=lambda p: p.relative_to(REPO).as_posix())
def test_relative_links_resolve(page):
    assert broken_links(page) == []


@pytest.mark.parametrize("page", doc_files(), ids=lambda p: p.relative_to(REPO).as_posix())
def test_commands_name_the_package_scripts_and_launch_files(page):
    assert unknown_commands(page) == []


@pytest.mark.parametrize("page", doc_files(), ids=lambda p: p.relative_to(REPO).as_posix())
def test_no_issue_numbers(page):
    found = [m.group(0) for m in ISSUE.finditer(page.read_text(encoding="utf-8"))]
    assert found == [], f"{page.name}: {found}"


def test_the_checks_catch_what_they_look_for(tmp_path):
    """The checkers on a page made to break each rule: a missing file, image and heading, a missing
    script and launch file, an issue number; links in code are not links."""
    (tmp_path / "other.md").write_text("# A heading, with `code`\n\n## A heading, with `code`\n", encoding="utf-8")
    page = tmp_path / "page.md"
    page.write_text(
        "# Page\n\n[ok](other.md#a-heading-with-code) [ok2](other.md#a-heading-with-code-1) [self](#page)\n"
        "[web](https://example.org/missing) ![gone](img/missing.png) [gone](missing.md)\n"
        "[bad anchor](other.md#no-such-heading) [ref]\n\n[ref]: nowhere.md\n\n"
        "`[not a link](nowhere_inline.md)`\n\n```bash\n[not a link](nowhere_fenced.md)\n"
        "rosrun offload_nav train --steps 1\nrosrun offload_nav no_such_script\n"
        "roslaunch -p 11411 offload_nav no_such.launch world:=x\nroslaunch offload_nav sim.launch\n```\n"
        "Text with `rosrun offload_nav <name>` and `roslaunch offload_nav missing_inline.launch`. See issue "
        "12.\n",
        encoding="utf-8")
    links = broken_links(page)
    assert len(links) == 4, links
    assert all(any(name in p for p in links) for name in ("img/missing.png", "missing.md", "#no-such-heading",
                                                          "nowhere.md"))
    commands = unknown_commands(page)
    assert sorted(commands) == sorted([
        "page.md: `rosrun offload_nav no_such_script`: no scripts/no_such_script",
        "page.md: `roslaunch offload_nav no_such.launch`: no launch/no_such.launch",
        "page.md: `roslaunch offload_nav missing_inline.launch`: no launch/missing_inline.launch"]), commands
    assert ISSUE.findall(page.read_text(encoding="utf-8")) == ["issue " "12"]
