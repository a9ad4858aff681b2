"""Explanations derived from the solver's answer: the rules that fired, cut into proof trees.

`proof` rewrites every rule into one that reports its firing instances, `supports` reads
what they reported and cuts it into bounded, well-founded trees, `trace` is the paper's
saliency trace T(u*), `verbalise` the template text, and `explainer` puts them together
for one decision.
"""
