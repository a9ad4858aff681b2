"""Learning a primitive library from labelled chains (CONTRACT section 5): `esec-lam kb learn`."""

from kb.learn.library import Result, learn, learn_files, read_chains

__all__ = ["Result", "learn", "learn_files", "read_chains"]
