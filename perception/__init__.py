"""Perception: video and detections to the weighted ``esec/1`` event chain.

Not implemented yet (issue 4). It may use kb's vocabulary and schema only.
"""
