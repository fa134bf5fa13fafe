"""Re-summarises a saved `quadstep benchmark --json` file with the current summary code
(quadstep.evaluation.benchmark.Summarise and FormatMarkdown), without re-running it:
rewrites the file's summary and writes the markdown the command would write now.

    .venv/bin/python analysis/benchmark_report.py analysis/results/random_terrain_test.json \
        --markdown analysis/results/random_terrain_test.md

`--add OTHER.json ...` first merges the runs of other benchmark files over the same
terrains (e.g. the blind baseline, run as its own sweep) into the file; `--figures DIR`
writes the benchmark's figures of the merged runs.
"""

import argparse
import json
import sys

from quadstep.evaluation.benchmark import FormatMarkdown, Summarise, WriteFigures
from quadstep.files import (check_output_file, check_output_folder, write_json_atomic,
                            write_text_atomic)


def _merge(document, other, name):
    """Adds other's runs (and its planners and maps) to document; same terrains only."""
    if [t["seed"] for t in other["terrains"]] != [t["seed"] for t in document["terrains"]]:
        sys.exit(f"benchmark_report.py: {name}: other terrains than the file's")
    if other.get("distribution") != document.get("distribution"):
        sys.exit(f"benchmark_report.py: {name}: another distribution than the file's")
    keys = {(r["scenario"], r["planner"], r["map"]) for r in document["runs"]}
    added = [r for r in other["runs"] if (r["scenario"], r["planner"], r["map"]) not in keys]
    document["runs"] += added
    for field in ("planners", "maps"):
        document[field] = list(dict.fromkeys(list(document.get(field, []))
                                             + list(other.get(field, []))))
    document["command"] = f"{document['command']}; {other['command']}"
    return len(added)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("json", help="a `quadstep benchmark --json` file (rewritten in place)")
    parser.add_argument("--markdown", required=True, metavar="OUT.md")
    parser.add_argument("--add", nargs="+", default=[], metavar="OTHER.json",
                        help="merge these benchmark files' runs (same terrains) first")
    parser.add_argument("--figures", default=None, metavar="DIR",
                        help="write the figures (PNG) of the merged runs into this folder")
    args = parser.parse_args(argv)
    check_output_file(args.markdown, "--markdown")
    if args.figures:
        check_output_folder(args.figures, "--figures")
    with open(args.json) as f:
        document = json.load(f)
    for name in args.add:
        with open(name) as f:
            print(f"{name}: {_merge(document, json.load(f), name)} runs added")
    document["summary"] = Summarise(document["runs"], document["terrains"])
    write_json_atomic(args.json, document)
    write_text_atomic(args.markdown, FormatMarkdown(document, document["summary"],
                                                    document["runs"]) + "\n")
    if args.figures:
        WriteFigures(document["summary"], args.figures,
                     title=f"{document.get('tag', '')}: {len(document['terrains'])} terrains")
    return 0


if __name__ == "__main__":
    sys.exit(main())
