"""`quadstep score --models DIR --data DATASET [--json OUT.json]`: one-step error of a model set."""

import argparse


def add_arguments(parser):
    parser.add_argument("--models", required=True, metavar="DIR", help="model-set folder (e.g. models/motion/aliengo_real)")
    parser.add_argument("--data", required=True, metavar="DATASET", help="dataset folder")
    parser.add_argument("--variant", default="full",
                        help="which fitted variant to score: full, no_history, no_feet, poly2, bayes (default full)")
    parser.add_argument("--json", default=None, metavar="OUT.json", help="write the result as JSON")


def run(args: argparse.Namespace) -> int:
    from quadstep.files import JsonOutput, check_output_file, write_outputs
    from quadstep.motion_models.dataset import check_velocity_definition, read_dataset
    from quadstep.motion_models.model_set import MotionModelSet
    from quadstep.motion_models.score import score
    if args.json:
        check_output_file(args.json, "--json")
    models = MotionModelSet.load(args.models, args.variant)
    data = read_dataset(args.data)
    check_velocity_definition(models.meta, data.meta, f"models {args.models}", f"dataset {args.data}")
    result = score(models, data)
    controller = (models.meta.get("controller") or {}).get("id")
    if controller and controller != (data.meta.get("controller") or {}).get("id"):
        print(f"note: models from controller {controller!r}, data from {data.meta.get('controller', {}).get('id')!r}")
    result.update(models=args.models, variant=args.variant, data=args.data, data_sha256=data.sha256)
    print(f"{result['n']} samples   RMSE / MAE")
    for name, unit in (("cdm", "m"), ("fdm", "m"), ("cvm", "m/s")):
        print(f"  {name} {result['rmse'][name]:.4f} / {result['mae'][name]:.4f} {unit}")
    if args.json:
        write_outputs([JsonOutput("--json", args.json, result)])
    return 0
