"""The paper's experiments (section 4) on Meta-World episodes and the real annotations in
../shared/data: `esec-lam eval` (evaluation/report.py)."""
