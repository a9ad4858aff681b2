"""Perception: video or detections to the weighted ``esec/1`` event chain (paper, section 3).

A video is read (``video``) and detected frame by frame (``detectors``: MediaPipe hands, a
colour or TorchScript object segmenter), or detections are replayed from a file (``formats``);
tracks follow the objects (``tracking``, ``tracks``), confidence-aware pairwise relations are
extracted per frame (``relations``) and debounced into events (``events``); ``perceive``
composes the stages, every threshold is in ``config``. It may use kb's schema, vocabulary
and errors only.
"""
