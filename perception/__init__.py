"""Perception: video or detections to the weighted ``esec/1`` event chain (paper, section 3).

Detections (`detectors/`, or replayed from `formats/`) -> tracks (`tracking`, `tracks`) ->
confidence-aware pairwise relations (`relations`) -> the event chain (`events`), composed by
`perceive`; every threshold is in `config.PerceptionConfig`. It may use kb's vocabulary, schema
and errors only.
"""
