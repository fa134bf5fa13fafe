"""`quadstep diagram`: writes the diagram as Graphviz DOT, and SVG where `dot` exists."""

import os
import shutil
import subprocess

from quadstep.cli_common import add_scenario_arguments, load_scenario_from_args
from quadstep.errors import UsageError
from quadstep.files import write_text_atomic


def add_arguments(parser):
    parser.add_argument("--out", default="diagrams", metavar="DIR",
                        help="output folder (default: diagrams)")
    parser.add_argument("--max-depth", type=int, default=1,
                        help="how deep into subsystems the graph goes (default: 1)")
    add_scenario_arguments(parser)


def ExportDiagram(diagram, out_dir: str, name: str, max_depth: int = 1):
    """Writes `name`.dot (and `name`.svg where Graphviz's `dot` exists); returns the paths."""
    os.makedirs(out_dir, exist_ok=True)
    dot_text = diagram.GetGraphvizString(max_depth=max_depth)
    dot_path = os.path.join(out_dir, f"{name}.dot")
    write_text_atomic(dot_path, dot_text)
    paths = [dot_path]
    dot = shutil.which("dot")
    if dot is None:
        print("note: Graphviz 'dot' not found, SVG not written (apt-get install graphviz)")
        return paths
    svg = subprocess.run([dot, "-Tsvg", dot_path], capture_output=True, text=True)
    if svg.returncode != 0:
        raise UsageError(f"dot failed on {dot_path}: {svg.stderr.strip().splitlines()[-1:]}")
    svg_path = os.path.join(out_dir, f"{name}.svg")
    write_text_atomic(svg_path, svg.stdout)
    paths.append(svg_path)
    return paths


def _diagrams(scenario):
    """(name, diagram) of every diagram quadstep exports, the most complete first."""
    from quadstep.diagram import MakeTraversalDiagram
    from quadstep.world import MakeStandingDiagram
    return [("traversal", MakeTraversalDiagram(scenario).diagram),
            ("world", MakeStandingDiagram(scenario)[0])]


def run(args):
    scenario = load_scenario_from_args(args)
    for name, diagram in _diagrams(scenario):
        for path in ExportDiagram(diagram, args.out, name, args.max_depth):
            print(f"wrote {path}")
    return 0
