"""`quadstep diagram`: writes the diagrams as Graphviz DOT, and SVG where `dot` exists.

Besides Drake's full graph of each diagram, it writes `overview.dot`/`.svg`: the
traversal diagram's top-level subsystems and the signals between them, without
port tables, small enough to read at page width (the README shows it). It is laid
out top to bottom: the loop's longest chain (plant, sensing, map, planner, log)
has seven systems, which left to right would need about 1,700 pt of width.
"""

import os
import re
import shutil
import subprocess

from quadstep.cli_common import add_scenario_arguments, load_scenario_from_args
from quadstep.errors import UsageError
from quadstep.files import check_output_folder, write_text_atomic

# Drake's generic port names (a PassThrough's `u`/`y`, a source's `y0`) say nothing
# about the signal, so an overview edge takes the other end's name instead.
_GENERIC_PORT_NAME = re.compile(r"^[uy]\d*$")


def add_arguments(parser):
    parser.add_argument("--out", default="diagrams", metavar="DIR",
                        help="output folder (default: diagrams)")
    parser.add_argument("--max-depth", type=int, default=1, metavar="N",
                        help="how deep into subsystems the full graphs go (default: 1)")
    add_scenario_arguments(parser)


def _write_dot_and_svg(dot_text: str, out_dir: str, name: str):
    """Writes `name`.dot (and `name`.svg where Graphviz's `dot` exists); returns the paths."""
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


def ExportDiagram(diagram, out_dir: str, name: str, max_depth: int = 1):
    """Writes Drake's graph of `diagram` as `name`.dot (and .svg); returns the paths."""
    return _write_dot_and_svg(diagram.GetGraphvizString(max_depth=max_depth), out_dir, name)


def _signal_name(source_port, destination_port) -> str:
    name = source_port.get_name()
    return destination_port.get_name() if _GENERIC_PORT_NAME.match(name) else name


def OverviewDot(diagram) -> str:
    """A left-to-right DOT graph of `diagram`'s top-level subsystems and their connections.

    Built from the diagram itself: one box per subsystem (its name, and its class in
    small type), one edge per pair of connected subsystems, labelled with the signals
    that flow along it; a signal named after the system that sends it (`foot_forces`
    out of `foot_forces`) is left unlabelled. Exported diagram ports appear as plain
    text nodes.
    """
    systems = diagram.GetSystems()
    node = {system.get_name(): f"s{i}" for i, system in enumerate(systems)}
    lines = [f"digraph {_quote(diagram.get_name() or 'diagram')} {{",
             "rankdir=TB; nodesep=0.3; ranksep=0.45;",
             'node [shape=box, style="rounded", fontname="Helvetica", fontsize=14, '
             'margin="0.12,0.06"];',
             'edge [fontname="Helvetica", fontsize=11, color="#555555", fontcolor="#333333"];']
    for system in systems:
        label = (f"<<B>{system.get_name()}</B><BR/>"
                 f'<FONT POINT-SIZE="10" COLOR="#666666">{type(system).__name__}</FONT>>')
        lines.append(f"{node[system.get_name()]} [label={label}];")
    signals = {}  # (source node, destination node) -> signal names, in connection order
    for (destination, input_index), (source, output_index) in diagram.connection_map().items():
        key = (node[source.get_name()], node[destination.get_name()])
        name = _signal_name(source.get_output_port(output_index),
                            destination.get_input_port(input_index))
        signals.setdefault(key, [])
        if name != source.get_name() and name not in signals[key]:
            signals[key].append(name)
    for (source, destination), names in sorted(signals.items()):
        label = "\\n".join(sorted(names))  # DOT's line break inside a label
        lines.append(f'{source} -> {destination} [label="{label}"];' if label
                     else f"{source} -> {destination};")
    for i in range(diagram.num_input_ports()):
        port = diagram.get_input_port(i)
        lines.append(f'in{i} [shape=plaintext, label="{port.get_name()}"];')
        for locator in diagram.GetInputPortLocators(port.get_index()):
            lines.append(f"in{i} -> {node[locator[0].get_name()]};")
    for i in range(diagram.num_output_ports()):
        port = diagram.get_output_port(i)
        source, _ = diagram.get_output_port_locator(port.get_index())
        lines.append(f'out{i} [shape=plaintext, label="{port.get_name()}"];')
        lines.append(f"{node[source.get_name()]} -> out{i};")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _quote(name: str) -> str:
    return '"' + name.replace('"', "'") + '"'


def _diagrams(scenario):
    """(name, diagram) of every diagram quadstep exports, the most complete first."""
    from quadstep.diagram import MakeTraversalDiagram
    from quadstep.world import MakeStandingDiagram
    return [("traversal", MakeTraversalDiagram(scenario).diagram),
            ("world", MakeStandingDiagram(scenario)[0])]


def run(args):
    check_output_folder(args.out, "--out")
    if args.max_depth < 0:
        raise UsageError(f"--max-depth must be non-negative, got {args.max_depth}")
    scenario = load_scenario_from_args(args)
    for name, diagram in _diagrams(scenario):
        paths = ExportDiagram(diagram, args.out, name, args.max_depth)
        if name == "traversal":
            paths += _write_dot_and_svg(OverviewDot(diagram), args.out, "overview")
        for path in paths:
            print(f"wrote {path}")
    return 0
