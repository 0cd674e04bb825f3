"""mtrack's library: one subpackage per pipeline stage plus the shared world and tracker.

Each stage exposes ``run(params, inputs..., out_dir) -> outputs`` and an artifact schema;
the CLI in :mod:`mtrack_cli` is a thin layer over these functions.
"""

__version__ = "0.1.0"
