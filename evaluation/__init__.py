"""Experiments of the paper, measured on the real annotations in ../shared/data."""
