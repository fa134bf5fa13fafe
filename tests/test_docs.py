"""The documentation stands alone in a clone: its links resolve, nothing points outside it."""

import os
import re

import pytest

from quadstep import resource_path

ROOT = resource_path()
# Markdown links and images, [text](target) and ![alt](target); the target up to a space or ")".
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
# Written in two pieces so that this file does not match itself.
OUTSIDE = re.compile("|".join([r"\.\./" + "shared", "/" + "work/"]))
TEXT_SUFFIXES = (".py", ".md", ".yaml", ".yml", ".toml", ".sdf", ".xml", ".cfg", ".txt")


def markdown_files():
    """README.md, docs/*.md and every other README in the repository."""
    paths = [os.path.join(ROOT, "README.md")]
    for folder, _, names in os.walk(ROOT):
        parts = os.path.relpath(folder, ROOT).split(os.sep)
        if parts[0].startswith(".") and parts[0] != "." or parts[0] in ("build", "out"):
            continue
        for name in names:
            path = os.path.join(folder, name)
            if path in paths:
                continue
            if name == "README.md" or (parts[0] == "docs" and name.endswith(".md")):
                paths.append(path)
    return sorted(paths)


def relative_links(path):
    """(line number, target) of every link in a Markdown file that is not a URL or an anchor."""
    links = []
    in_code = False
    with open(path, encoding="utf-8") as f:
        for number, line in enumerate(f, 1):
            if line.lstrip().startswith("```"):
                in_code = not in_code
            if in_code:
                continue
            for target in LINK.findall(line):
                if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
                    continue  # https:, mailto:, ... and links within the page
                links.append((number, target.split("#")[0]))
    return links


def broken_links(path, root=ROOT):
    """Links of a Markdown file that lead to no file, or out of `root`."""
    folder = os.path.dirname(path)
    broken = []
    for number, target in relative_links(path):
        resolved = os.path.normpath(os.path.join(folder, target))
        inside = os.path.commonpath([resolved, root]) == root
        if not inside or not os.path.exists(resolved):
            broken.append(f"{os.path.relpath(path, root)}:{number}: {target}")
    return broken


def outside_references(paths):
    found = []
    for path in paths:
        with open(path, encoding="utf-8", errors="replace") as f:
            for number, line in enumerate(f, 1):
                if OUTSIDE.search(line):
                    found.append(f"{os.path.relpath(path, ROOT)}:{number}: {line.strip()}")
    return found


def shipped_text_files():
    """The source, documentation, configuration and model files (not the results' JSON)."""
    paths = [os.path.join(ROOT, name) for name in ("README.md", "Makefile", "pyproject.toml")]
    for top in ("src", "docs", "analysis", "models", "data", "scenarios", "tests", "diagrams"):
        for folder, _, names in os.walk(os.path.join(ROOT, top)):
            if "__pycache__" in folder or ".egg-info" in folder:
                continue
            paths += [os.path.join(folder, n) for n in names if n.endswith(TEXT_SUFFIXES)]
    return sorted(p for p in paths if os.path.isfile(p))


def test_the_readme_and_docs_exist():
    names = [os.path.relpath(p, ROOT) for p in markdown_files()]
    for name in ("README.md", "docs/cli.md", "docs/scenario-format.md", "analysis/README.md",
                 "data/README.md", "models/aliengo/README.md"):
        assert name in names


@pytest.mark.parametrize("path", markdown_files(), ids=lambda p: os.path.relpath(p, ROOT))
def test_every_relative_link_and_image_exists(path):
    assert broken_links(path) == []


def test_no_file_points_outside_the_repository():
    assert outside_references(shipped_text_files()) == []


def test_the_readme_shows_the_overview_diagram_and_links_the_full_one():
    targets = [target for _, target in relative_links(os.path.join(ROOT, "README.md"))]
    assert "diagrams/overview.svg" in targets
    assert "diagrams/traversal.svg" in targets


def test_the_checks_catch_what_they_look_for(tmp_path):
    page = tmp_path / "README.md"
    page.write_text("See [the format](../" + "shared/contracts.md) and ![a](missing.png),\n"
                    "[ok](README.md), [web](https://drake.mit.edu), [here](#top).\n"
                    "```\n[not a link](inside/code.md)\n```\n")
    assert [target for _, target in relative_links(str(page))] == [
        "../" + "shared/contracts.md", "missing.png", "README.md"]
    assert len(broken_links(str(page), root=str(tmp_path))) == 2
    assert len(outside_references([str(page)])) == 1


def test_scenario_format_documents_every_field():
    import dataclasses as dc

    import typing

    from quadstep.scenario import Scenario
    text = open(os.path.join(ROOT, "docs", "scenario-format.md"), encoding="utf-8").read()
    # Every dataclass reachable from Scenario: nested blocks, list items, union members.
    classes, queue = [], [Scenario]
    while queue:
        cls = queue.pop(0)
        if cls in classes:
            continue
        classes.append(cls)
        for hint in typing.get_type_hints(cls).values():
            stack = [hint]
            while stack:
                t = stack.pop()
                if dc.is_dataclass(t):
                    queue.append(t)
                stack += list(typing.get_args(t))
    assert {"Gap", "Step", "Box", "PlannerConfig"} <= {c.__name__ for c in classes}
    missing = []
    for cls in classes:
        # A field appears in backquotes, alone or with its block: `x_min` or `terrain.x_min`.
        missing += [f"{cls.__name__}.{f.name}" for f in dc.fields(cls)
                    if not re.search(rf"`([a-z_]+\.)?{f.name}`", text)]
    assert missing == []


def test_cli_doc_covers_every_command_and_flag():
    from quadstep.cli import build_parser
    text = open(os.path.join(ROOT, "docs", "cli.md"), encoding="utf-8").read()
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    missing = []
    for name, sub in commands.items():
        nested = [a for a in sub._actions if a.__class__.__name__ == "_SubParsersAction"]
        leaves = ([(f"{name} {n}", p) for n, p in nested[0].choices.items()] if nested
                  else [(name, sub)])
        for full_name, leaf in leaves:
            if f"quadstep {full_name}" not in text:
                missing.append(f"quadstep {full_name}")
            for action in leaf._actions:
                for flag in action.option_strings:
                    if flag.startswith("--") and flag != "--help" and flag not in text:
                        missing.append(f"quadstep {full_name} {flag}")
    assert missing == []


def test_overview_dot_has_every_system_and_connection():
    from quadstep.scenario import LoadScenario
    from quadstep.world import MakeStandingDiagram
    from quadstep.world_cli import OverviewDot
    diagram, _ = MakeStandingDiagram(LoadScenario(None, "flat"))
    dot = OverviewDot(diagram)
    for system in diagram.GetSystems():
        assert f"<B>{system.get_name()}</B>" in dot
    pairs = {(d.get_name(), s.get_name()) for (d, _), (s, _) in diagram.connection_map().items()}
    assert dot.count(" -> ") >= len(pairs) > 0
    assert "rankdir=TB" in dot


def test_committed_overview_is_current():
    from quadstep.diagram import MakeTraversalDiagram
    from quadstep.scenario import LoadScenario
    from quadstep.world_cli import OverviewDot
    diagram = MakeTraversalDiagram(LoadScenario(None, "scenario_1")).diagram
    committed = open(resource_path("diagrams", "overview.dot"), encoding="utf-8").read()
    assert committed == OverviewDot(diagram), "run `quadstep diagram` (make diagram)"
