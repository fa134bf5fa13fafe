"""`quadstep import-log --format FORMAT IN.csv [IN.csv ...] --out DATASET`: a robot's log -> a dataset."""

import argparse

from quadstep.errors import UsageError


def add_arguments(parser):
    from quadstep.motion_models.importers import FORMATS, get_format
    parser.add_argument("--format", required=True, choices=sorted(FORMATS),
                        help="the log format (aliengo-footsteps: the real Aliengo's 48-column footstep logs, see data/README.md)")
    parser.add_argument("inputs", nargs="+", metavar="IN.csv", help="log files, imported in this order")
    parser.add_argument("--out", required=True, metavar="DATASET", help="dataset folder to write")
    parser.add_argument("--force", action="store_true",
                        help="replace the dataset already in --out")
    parser.add_argument("--controller-id", default=None,
                        help="override the controller id recorded in meta.json (default: the format's)")
    group = parser.add_argument_group("format options")
    for name in sorted(FORMATS):
        module = get_format(name)
        if hasattr(module, "add_options"):
            module.add_options(group)


def format_counts(kept, dropped):
    total = kept + sum(dropped.values())
    lines = [f"kept {kept} footsteps of {total} rows"]
    for reason, count in dropped.items():
        lines.append(f"dropped {count:6d}  {reason}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from quadstep.files import Output, write_outputs
    from quadstep.motion_models.dataset import check_dataset_output, write_dataset
    from quadstep.motion_models.importers import get_format
    module = get_format(args.format)
    check_dataset_output(args.out, "--out", force=args.force)
    result = module.import_files(args.inputs, args)
    if result.kept == 0:
        raise UsageError(f"no footstep kept from {', '.join(args.inputs)}: nothing to write")
    meta = dict(result.meta)
    if args.controller_id:
        meta["controller"] = dict(meta.get("controller", {}), id=args.controller_id)
    for f in meta.get("source", {}).get("files", []):
        print(f"{f['name']}: kept {f['kept']} of {f['rows']} rows; dropped "
              + ", ".join(f"{k} {v}" for k, v in f["dropped"].items()))
    write_outputs([Output("--out", args.out,
                          lambda path: write_dataset(path, result.samples, meta))])
    print(format_counts(result.kept, result.dropped))
    print(f"wrote {args.out}")
    return 0
