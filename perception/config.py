"""Every threshold of predicate extraction, tracking and event detection, in one place.

Lengths are fractions of the objects' own size (the square root of a box's area; for a
pair, the smaller of the two), speeds are object sizes per second, and durations are
seconds, so the same scene filmed at 320x240 or 1280x960, at 15 or 60 fps, gives the
same relations. Only `surface_area` refers to the image: a support surface is what
covers a large share of the frame.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any


@dataclass(frozen=True)
class PerceptionConfig:
    # ---- detections --------------------------------------------------------------------
    #: below this detection score an object is not observed at that frame (relations UNK)
    min_score: float = 0.3
    #: the score thresholds (min_score, tau_event) are read relative to the recording's score level:
    #: this quantile of its detections' scores, at most 1 (`Tracks.level`). A scale common to every
    #: score (a detector less sure of everything in poor light; perception.noise's factor) then
    #: cancels, as the KB's relative scoring cancels it in the decision; 0: read them as given
    level_quantile: float = 0.9

    # ---- support: the paper's g, how far a measurement lies past the threshold of its value -----
    #: g ranges over [least_support, 1]: least_support exactly at a threshold (and where the measure
    #: of a value is missing), 1 once the measurement is a full threshold-width past it
    least_support: float = 0.5

    # ---- contact -------------------------------------------------------------------------
    #: boxes (or masks) closer than this gap touch: T; the support falls to least_support at the gap
    contact_gap: float = 0.05
    #: the support of contact decided by masks, touching or not: masks are strong evidence either way,
    #: but carry no distance to grade it by
    mask_support: float = 0.9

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
    #: the support of contact N (and of the SSR that follows) for an object whose lower edge lies
    #: outside a surface's box: clear from the boxes, but not graded by a distance
    off_surface_support: float = 0.75
    #: the support of a hand above a surface (and the surface below it): its box over the surface's
    #: region says it is over it, not how high (boxes cannot tell a hand on a table)
    hand_over_support: float = 0.8

    # ---- dynamic spatial relations ----------------------------------------------------------------
    #: window over which distance trends and speeds are measured
    window: float = 0.25
    #: an object moves above this speed and rests again below rest_share of it (hysteresis); the
    #: support of resting on a surface grows as the speed falls below move_speed, that of being
    #: carried as it rises above rest_share of it
    move_speed: float = 0.6
    rest_share: float = 0.5
    #: the pair's distance changes at least this fast to be getting close / moving apart
    approach_speed: float = 0.4
    #: two moving objects move together while their relative speed stays below this
    together_speed: float = 0.35
    #: after approaching or moving together, a pair that comes to rest is halting together this long
    halt_time: float = 0.5

    # ---- tracking ----------------------------------------------------------------------------------
    #: the least IoU (box, or mask where both have one) that associates a detection with a track
    match_iou: float = 0.2
    #: below match_iou, a detection still matches a track of its category whose predicted centre is
    #: this close (in the track's size): a small object that moves fast overlaps little with its past box
    match_distance: float = 0.5
    #: a track missed for up to this long keeps its id and is predicted at constant velocity
    max_gap: float = 0.5
    #: the frames it missed get the interpolated box with this share of the lesser neighbouring score
    gap_score: float = 0.5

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
        check_ranges(self, ("min_score", "level_quantile", "least_support", "mask_support", "inside_share",
                            "on_overlap", "surface_area", "off_surface_support", "hand_over_support", "rest_share",
                            "match_iou", "gap_score", "tau_event"))
        for name in ("mask_support", "off_surface_support", "hand_over_support"):
            if getattr(self, name) < self.least_support:
                raise ValueError(f"PerceptionConfig.{name} is a support in [least_support, 1], got "
                                 f"{getattr(self, name)!r} below {self.least_support!r}")

    def frames(self, seconds: float, fps: float) -> int:
        """A duration in frames at ``fps`` (at least one)."""
        return max(1, round(seconds * fps))


def check_ranges(config: Any, shares: tuple[str, ...]) -> None:
    """Every field of a config dataclass >= 0 and those named in ``shares`` <= 1, else a ValueError
    naming the field."""
    kind = type(config).__name__
    for f in fields(config):
        value = getattr(config, f.name)
        if not value >= 0:
            raise ValueError(f"{kind}.{f.name} must be >= 0, got {value!r}")
    for name in shares:
        if getattr(config, name) > 1:
            raise ValueError(f"{kind}.{name} is a share in [0, 1], got {getattr(config, name)!r}")


DEFAULT_CONFIG = PerceptionConfig()
