"""The ``mtrack`` command line: a thin typer layer over :mod:`stages`."""
