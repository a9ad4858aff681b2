"""Data sets recorded or read for the experiments: Meta-World expert episodes (``metaworld``)."""
