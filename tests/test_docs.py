"""The README and the pages of docs/ say what a user gets.

- Every fenced block names its language, and every block that is a shell command or Python
  is run here (in a fresh folder per page that links the clone's packages, blocks of a page
  in order, each bounded in time) unless a ``<!-- docs-test: skip REASON -->`` line stands
  right before it; ``<!-- docs-test: file NAME -->`` writes the block that follows into that
  folder as ``NAME`` instead (a TOML scenario, a controller module) for the blocks after it.
- The README's two top commands are the steps that ``.ci/run`` takes, and the README stays
  short and quotes no dated measurement (those live in docs/performance.md).
- Every ``docs/design.md §N`` citation in the repository names a section of docs/design.md,
  and nothing cites the design notes or the paper through the workplace's ``shared/``.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shlex
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
DESIGN = ROOT / "docs" / "design.md"
PAGES = [README, *sorted((ROOT / "docs").rglob("*.md"))]
SHELL = {"bash", "sh", "shell", "console"}
PYTHON = {"python", "py"}
#: Top-level folders of the clone that a page's blocks may name by path (linked, not copied).
CLONE_FOLDERS = ("auvsim", "controllers", "telemetry", "model")
BLOCK_TIMEOUT_S = 300.0
FENCE = re.compile(r"^(?P<indent> {0,3})(?P<fence>`{3,}|~{3,})(?P<lang>[\w+-]*)\s*$")
MARKER = re.compile(r"^\s*<!--\s*docs-test:\s*(?P<kind>\w+)\s*(?P<arg>.*?)\s*-->\s*$")
#: Text files whose comments and docstrings may cite the design page.
CITING_SUFFIXES = {".py", ".md", ".toml", ".xml", ".c", ".parm", ".yml", ".yaml", ".txt", ""}


@dataclass(frozen=True)
class Block:
    page: Path
    line: int  # 1-based line of the opening fence
    lang: str
    text: str
    marker: str | None  # "skip" or "file", or None
    marker_arg: str

    @property
    def where(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"

    @property
    def runnable(self) -> bool:
        return self.lang in SHELL | PYTHON


def blocks_of(page: Path) -> list[Block]:
    """The fenced blocks of a Markdown page, each with the marker line right above it."""
    lines = page.read_text(encoding="utf-8").splitlines()
    found, k = [], 0
    while k < len(lines):
        opening = FENCE.match(lines[k])
        if not opening:
            k += 1
            continue
        fence, indent = opening["fence"], len(opening["indent"])
        end = k + 1
        while end < len(lines) and not lines[end].strip().startswith(fence):
            end += 1
        if end == len(lines):
            raise AssertionError(f"{page.relative_to(ROOT)}:{k + 1}: fence never closed")
        body = "\n".join(line[indent:] for line in lines[k + 1 : end]) + "\n"
        above = lines[k - 1] if k > 0 else ""
        marker = MARKER.match(above)
        found.append(
            Block(
                page,
                k + 1,
                opening["lang"].lower(),
                body,
                marker["kind"] if marker else None,
                marker["arg"] if marker else "",
            )
        )
        k = end + 1
    return found


ALL_BLOCKS = [block for page in PAGES for block in blocks_of(page)]


def test_every_block_names_its_language_and_every_marker_is_known():
    untagged = [b.where for b in ALL_BLOCKS if not b.lang]
    assert not untagged, (
        f"fenced blocks without a language (say bash, python, toml, text): {untagged}"
    )
    bad = [
        f"{b.where}: {b.marker} {b.marker_arg!r}"
        for b in ALL_BLOCKS
        if b.marker is not None and (b.marker not in ("skip", "file") or not b.marker_arg)
    ]
    assert not bad, f"markers must be 'skip REASON' or 'file NAME': {bad}"


def test_every_marker_stands_right_before_a_block():
    fence_lines = {(b.page, b.line - 1) for b in ALL_BLOCKS}
    dangling = [
        f"{page.relative_to(ROOT)}:{k}"
        for page in PAGES
        for k, line in enumerate(page.read_text(encoding="utf-8").splitlines(), start=1)
        if MARKER.match(line) and (page, k) not in fence_lines
    ]
    assert not dangling, f"docs-test markers not on the line right before a fence: {dangling}"


def _environment() -> dict[str, str]:
    env = dict(os.environ)  # AUVSIM_CACHE_DIR: the session's (tests/conftest.py)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["MPLBACKEND"] = "Agg"
    env.pop("PYTHONPATH", None)
    return env


def _run(block: Block, folder: Path) -> None:
    if block.lang in SHELL:
        argv = ["bash", "-euo", "pipefail", "-c", block.text]
    else:
        argv = [sys.executable, "-c", block.text]
    with subprocess.Popen(
        argv,
        cwd=folder,
        env=_environment(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        text=True,
        start_new_session=True,  # a block's background jobs go with it on a timeout
    ) as proc:
        try:
            output, _ = proc.communicate(timeout=BLOCK_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            output, _ = proc.communicate()
            pytest.fail(
                f"{block.where}: still running after {BLOCK_TIMEOUT_S} s:\n{output[-3000:]}"
            )
    if proc.returncode != 0:
        pytest.fail(
            f"{block.where}: exit status {proc.returncode}:\n{block.text}\n{output[-3000:]}"
        )


RUN_PAGES = [
    page for page in PAGES if any(b.runnable and b.marker is None for b in blocks_of(page))
]


@pytest.mark.slow
@pytest.mark.parametrize("page", RUN_PAGES, ids=[str(p.relative_to(ROOT)) for p in RUN_PAGES])
def test_the_blocks_of_a_page_run(page, tmp_path):
    for name in CLONE_FOLDERS:
        (tmp_path / name).symlink_to(ROOT / name, target_is_directory=True)
    for block in blocks_of(page):
        if block.marker == "file":
            (tmp_path / block.marker_arg).write_text(block.text, encoding="utf-8")
        elif block.runnable and block.marker is None:
            _run(block, tmp_path)


# --- the README ----------------------------------------------------------------------------


def _ci_steps() -> list[str]:
    """The lines of .ci/run, continuations joined, comments left out."""
    text = (ROOT / ".ci" / "run").read_text(encoding="utf-8").replace("\\\n", " ")
    steps = []
    for line in text.splitlines():
        line = line.split(" #", 1)[0].strip()
        if line and not line.startswith("#"):
            steps.append(line)
    return steps


def _normalised(command: str) -> tuple[str, ...]:
    """A command as words, with what does not change its effect left out: ``python -m pip``
    is ``pip``, pip's ``-q`` and ``--quiet``, the extras of an editable install as a set."""
    try:
        words = shlex.split(command)
    except ValueError:  # a shell construct (if/then, a subshell): not a command of the README
        return (command,)
    if words[:3] == ["python", "-m", "pip"]:
        words = ["pip", *words[3:]]
    if words[:1] == ["pip"]:
        words = [w for w in words if w not in ("-q", "--quiet")]
    return tuple(words)


def _extras(target: str) -> set[str]:
    found = re.fullmatch(r"\.(?:\[(?P<extras>[\w,-]+)\])?", target)
    assert found, f"not an install of this folder: {target!r}"
    return set(found["extras"].split(",")) if found["extras"] else set()


def _top_commands() -> tuple[str, str]:
    first = ALL_BLOCKS[0]
    assert first.page == README and first.line <= 20, "the README opens with its two commands"
    commands = [line for line in first.text.splitlines() if line and not line.startswith("#")]
    assert len(commands) == 2, f"expected two commands at the top of the README: {commands}"
    return commands[0], commands[1]


def _covered_by_ci(steps: list[str], what: str) -> None:
    """Each ``&&`` step of ``what`` is one of .ci/run's, in the same order; an editable
    install may carry more extras in CI than in the README (the docs build)."""
    ci = [_normalised(step) for step in _ci_steps()]
    position = 0
    for step in steps:
        words = _normalised(step)
        for k in range(position, len(ci)):
            same = ci[k] == words
            if words[:3] == ("pip", "install", "-e") and ci[k][:3] == words[:3]:
                same = len(words) == len(ci[k]) == 4 and _extras(words[3]) <= _extras(ci[k][3])
            if same:
                position = k + 1
                break
        else:
            pytest.fail(f"README {what}: {step!r} is not a step of .ci/run after {position}")


def test_the_test_command_is_what_ci_runs():
    _, tests = _top_commands()
    _covered_by_ci(tests.split(" && "), "test command")
    assert _ci_steps()[-1] == 'exit "$status"' and any(
        step.startswith("python -m pytest -q") for step in _ci_steps()
    )


def test_the_main_job_sets_up_as_ci_does_and_runs_reproduce():
    main, _ = _top_commands()
    *setup, job = main.split(" && ")
    _covered_by_ci(setup, "main job")
    assert job == "auvsim reproduce"
    from auvsim.cli.main import build_parser

    arguments = build_parser().parse_args(["reproduce"])
    assert arguments.command == "reproduce"


def test_the_readme_is_short_and_quotes_no_dated_measurement():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 300
    dated = re.findall(
        r"20\d\d-\d\d-\d\d|load average|\b\d+(?:\.\d+)? ?(?:min|s) (?:of|for)\b", text
    )
    assert not dated, f"dated numbers belong on docs/performance.md: {dated}"


# --- citations -----------------------------------------------------------------------------

CITATION = re.compile(r"docs/design\.md (§[\d.]+(?:(?:, | and )§[\d.]+)*)")
OLD_NAME = re.compile(r"DESIGN(?:\.md\b| §)")
SHARED_DOCUMENT = re.compile(r"shared/(?:DESIGN|paper|benchmarks/README)")


def _design_sections() -> set[str]:
    sections = set()
    for line in DESIGN.read_text(encoding="utf-8").splitlines():
        if heading := re.match(r"#{2,3} (\d+(?:\.\d+)?)\.? ", line):
            sections.add(heading[1])
    return sections


def _repository_text_files() -> list[Path]:
    listed = subprocess.run(
        ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, text=True, check=False
    )
    if listed.returncode == 0 and listed.stdout:
        paths = [ROOT / name for name in listed.stdout.split("\0") if name]
    else:  # not a git checkout (an unpacked sdist): every file under the root
        paths = [p for p in ROOT.rglob("*") if ".venv" not in p.parts and ".git" not in p.parts]
    this = Path(__file__).resolve()
    return [p for p in paths if p.is_file() and p.suffix in CITING_SUFFIXES and p.resolve() != this]


def test_the_design_page_has_the_sections_the_code_cites():
    assert {"1", "2", "3", "4", "5", "6", "7", "8", "9"} <= _design_sections()


def test_every_design_citation_names_a_section_that_exists():
    sections = _design_sections()
    broken, cited = [], 0
    for path in _repository_text_files():
        for k, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines()):
            for found in CITATION.finditer(line):
                for section in re.findall(r"§([\d.]+)", found[1]):
                    cited += 1
                    if section.rstrip(".") not in sections:
                        broken.append(f"{path.relative_to(ROOT)}:{k + 1}: §{section}")
    assert cited > 40, f"only {cited} citations found: is the pattern still the one used?"
    assert not broken, f"citations of sections docs/design.md does not have: {broken}"


def test_nothing_cites_the_design_notes_or_the_paper_outside_the_repository():
    stale = []
    for path in _repository_text_files():
        for k, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines()):
            if OLD_NAME.search(line) or SHARED_DOCUMENT.search(line):
                stale.append(f"{path.relative_to(ROOT)}:{k + 1}: {line.strip()[:80]}")
    assert not stale, f"cite docs/design.md (in the repository) instead: {stale}"


def test_the_readme_links_to_pages_and_anchors_that_exist():
    """The README is not part of the site, so mkdocs does not check its links: this does."""
    toc = pytest.importorskip("markdown.extensions.toc", reason="the docs extra is not installed")
    broken = []
    for target in re.findall(r"\]\(([^)\s]+)\)", README.read_text(encoding="utf-8")):
        if re.match(r"[a-z]+://", target):
            continue
        path, _, anchor = target.partition("#")
        if not (ROOT / path).is_file():
            broken.append(target)
        elif anchor:
            headings = re.findall(r"^#{1,6} (.+)$", (ROOT / path).read_text(encoding="utf-8"), re.M)
            if anchor not in {toc.slugify(h, "-") for h in headings}:
                broken.append(target)
    assert not broken, f"README links to nothing: {broken}"


def test_the_api_reference_shows_sphinx_roles_as_code():
    griffe = pytest.importorskip("griffe", reason="the docs extra is not installed")
    assert griffe  # the extension module imports it
    spec = importlib.util.spec_from_file_location("roles", ROOT / "docs" / "griffe_sphinx_roles.py")
    roles = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(roles)
    text = "Runs :class:`~auvsim.runs.core.SteppingCore` (:mod:`auvsim.runs.loop`). Each cycle::"
    assert roles.markdown_of(text) == "Runs `SteppingCore` (`auvsim.runs.loop`). Each cycle:"
