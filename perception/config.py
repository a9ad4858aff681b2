"""Every threshold of predicate extraction, tracking and event detection, in one place.

Lengths are fractions of the objects' own size (the square root of a box's area; for a
pair, the smaller of the two), speeds are object sizes per second, and durations are
seconds, so the same scene filmed at 320x240 or 1280x960, at 15 or 60 fps, gives the
same relations. Only `surface_area` refers to the image: a support surface is what
covers a large share of the frame.
"""

from __future__ import annotations

from dataclasses import dataclass, fields


@dataclass(frozen=True)
class PerceptionConfig:
    # ---- detections --------------------------------------------------------------------
    #: below this detection score an object is not observed at that frame (relations UNK)
    min_score: float = 0.3

    # ---- contact -------------------------------------------------------------------------
    #: boxes (or masks) closer than this gap touch: T; the confidence falls to 0.5 at the gap
    contact_gap: float = 0.05

    # ---- static spatial relations (paper, section 3.4; priority inside > on > above/below > around)
    #: inside: the share of i's area (mask, else box) within j's, and j at least this much larger
    inside_share: float = 0.85
    inside_larger: float = 1.5
    #: on: horizontal overlap (share of the narrower box) and |bottom(i) - top(j)| tolerance
    on_overlap: float = 0.3
    on_tolerance: float = 0.15
    #: above/below: centroids apart vertically by this (in mean box heights) with overlapping columns
    vertical_offset: float = 0.25
    #: around: partial overlap or a gap up to this, when nothing stronger holds
    around_gap: float = 0.5

    # ---- large support surfaces (tables, boards) -------------------------------------------------
    #: a box covering this share of the image is a surface: overlap with it says nothing, so an
    #: object on it is one whose lower edge lies within it and that no hand carries (see relations.py)
    surface_area: float = 0.2

    # ---- dynamic spatial relations ----------------------------------------------------------------
    #: window over which distance trends and speeds are measured
    window: float = 0.25
    #: an object moves above this speed and rests again below half of it (hysteresis)
    move_speed: float = 0.6
    #: the pair's distance changes at least this fast to be getting close / moving apart
    approach_speed: float = 0.4
    #: two moving objects move together while their relative speed stays below this
    together_speed: float = 0.35
    #: after approaching or moving together, a pair that comes to rest is halting together this long
    halt_time: float = 0.5

    # ---- tracking ----------------------------------------------------------------------------------
    #: the least IoU (box, or mask where both have one) that associates a detection with a track
    match_iou: float = 0.2
    #: a track missed for up to this long keeps its id and is predicted at constant velocity
    max_gap: float = 0.5

    # ---- events --------------------------------------------------------------------------------------
    #: a relation change becomes an event when it persists this long and its median confidence
    #: over that time reaches tau_event (the paper's event threshold)
    min_duration: float = 0.1
    tau_event: float = 0.5
    #: changes closer than this are one event (the relations of one transition rarely change on
    #: the same frame: contact before the distance trend settles)
    merge_window: float = 0.25
    #: frames per second assumed where the input gives none
    default_fps: float = 30.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not value >= 0:
                raise ValueError(f"PerceptionConfig.{f.name} must be >= 0, got {value!r}")
        for name in ("min_score", "inside_share", "on_overlap", "surface_area", "match_iou", "tau_event"):
            if getattr(self, name) > 1:
                raise ValueError(f"PerceptionConfig.{name} is a share in [0, 1], got {getattr(self, name)!r}")

    def frames(self, seconds: float, fps: float) -> int:
        """A duration in frames at ``fps`` (at least one)."""
        return max(1, round(seconds * fps))


DEFAULT_CONFIG = PerceptionConfig()
