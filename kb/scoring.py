"""How an observed relation's confidence is scored: the `scoring` constant of the rules.

    credit([900, 540, 300], "relative")  ->  [1000, 600, 333]

``relative`` (the default, chosen by leave-one-seed-out on the Meta-World train seeds, README "Scoring
that degrades gracefully"): a confidence counts relative to the level of its state, the state's most
confident observed relation (W * 1000 // L, permille), so a fall of perception's confidences common to
a state cancels, while an absent relation still counts 0 (idle still means nothing fits).
``paper``: as observed, the paper's sigma (with tau_feas fixed, every event goes idle once perception's
noise pulls the confidences under it). ``mean``: relative to the mean of the state's observed
confidences, at most 1000 (measured, not chosen).

kb/rules/state.lp (holds/6 through credit_scale/3) is the rules' copy of this arithmetic,
kb/learn/examples.py (state_of) the learner's: the learned model is reproduced exactly by the rules
(tests/kb/test_learn.py).
"""

from __future__ import annotations

from collections.abc import Sequence

SCORINGS = ("relative", "paper", "mean")
DEFAULT_SCORING = "relative"


def check(scoring: str) -> str:
    if scoring not in SCORINGS:
        raise ValueError(f"scoring must be one of {', '.join(SCORINGS)}, got {scoring!r}")
    return scoring


def credit(observed: Sequence[int], scoring: str = DEFAULT_SCORING) -> list[int]:
    """The scored confidences (permille) of one state's observed relations ``observed`` (permille,
    each > 0, UNK left out), in their order, as kb/rules/state.lp computes them."""
    check(scoring)
    if scoring == "paper" or not observed:
        return list(observed)
    if scoring == "relative":
        level = max(observed)
        return [w * 1000 // level for w in observed]
    mean = sum(observed) // len(observed)
    return [1000 if w >= mean else w * 1000 // mean for w in observed]
