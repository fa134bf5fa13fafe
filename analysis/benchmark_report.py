"""Re-summarises a saved `quadstep benchmark --json` file with the current summary code
(quadstep.evaluation.benchmark.Summarise and FormatMarkdown), without re-running it:
rewrites the file's summary and writes the markdown the command would write now.

    .venv/bin/python analysis/benchmark_report.py analysis/results/random_terrain_test.json \
        --markdown analysis/results/random_terrain_test.md
"""

import argparse
import json
import sys

from quadstep.evaluation.benchmark import FormatMarkdown, Summarise
from quadstep.files import check_output_file, write_json_atomic, write_text_atomic


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("json", help="a `quadstep benchmark --json` file (rewritten in place)")
    parser.add_argument("--markdown", required=True, metavar="OUT.md")
    args = parser.parse_args(argv)
    check_output_file(args.markdown, "--markdown")
    with open(args.json) as f:
        document = json.load(f)
    document["summary"] = Summarise(document["runs"], document["terrains"])
    write_json_atomic(args.json, document)
    write_text_atomic(args.markdown, FormatMarkdown(document, document["summary"],
                                                    document["runs"]) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
