"""Batch processing of recording collections on Ray (``esec-lam batch``).

``inputs`` finds the recordings, ``work`` answers one (what ``infer --json`` prints), ``runner``
runs those answers as Ray tasks, ``results`` writes the JSON Lines output and its Parquet summary,
``command`` is the subcommand. Only ``runner`` imports Ray, and only when a batch runs.
"""
