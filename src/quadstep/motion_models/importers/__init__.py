"""Robot-log importers: each turns one robot's log format into a quadstep dataset.

A format is one module here that provides

    DESCRIPTION: str
    add_options(parser)                      # optional extra flags of `import-log`
    import_files(paths, options) -> ImportResult

and one line in `FORMATS`. Nothing else in quadstep changes when a format is added.
"""

import dataclasses as dc
import importlib

from quadstep.errors import UsageError

# format name -> module (relative to this package)
FORMATS = {
    "aliengo-footsteps": "quadstep.motion_models.importers.aliengo_footsteps",
}


@dc.dataclass
class ImportResult:
    """What an importer returns.

    Attributes:
        samples: column dict for `write_dataset` (see dataset.make_samples).
        kept: number of samples kept.
        dropped: reason -> number of rows dropped for it (every input line is either
            kept as the touchdown t of one sample or dropped for exactly one reason).
        meta: source / controller / options for the dataset's meta.json.
    """
    samples: dict
    kept: int
    dropped: dict
    meta: dict


def get_format(name):
    """The importer module of format `name`; UsageError listing the known ones otherwise."""
    if name not in FORMATS:
        raise UsageError(f"unknown log format {name!r}; known formats: {', '.join(sorted(FORMATS))}")
    return importlib.import_module(FORMATS[name])
