"""The thresholds of the metric (3D) relations, in metres and seconds.

Where depth or 3D boxes are given, sizes are known in metres and the relations are read in
the world's gravity frame, so these thresholds are physical quantities rather than shares of
an object's image size (perception.config holds those of the 2D rules). Depth noise follows
the axial model of a structured-light sensor, sigma(z) = noise_base + noise_quad (z - 0.4)^2
metres (Nguyen, Izadi and Lovell, 3DIMPVT 2012: 1.2 mm at 0.4 m, 5 mm at 1.8 m), since that
is the worst common case; time-of-flight and stereo sensors are better or comparable.
"""

from __future__ import annotations

from dataclasses import dataclass

from perception.config import check_ranges


@dataclass(frozen=True)
class Config3D:
    # ---- points of a detection -----------------------------------------------------------
    #: without a mask, a box's central part this wide and, from its top, this much lower (a share of
    #: the box) gives the points, down to the box's lower edge
    inner: float = 0.5
    #: at most this many points per object (deterministic stride over its pixels)
    max_points: int = 400
    #: points farther than this many robust standard deviations (1.4826 MAD) from the median depth are
    #: background or occluders, dropped; never closer than trim_floor metres
    trim_sigmas: float = 3.0
    trim_floor: float = 0.02
    #: an object with this many valid points is fully measured (fewer: lower confidence)
    full_points: int = 30
    #: below this many valid points an object has no 3D reading at that frame (2D rules decide)
    min_points: int = 5

    # ---- sensor noise (module doc) ---------------------------------------------------------------
    noise_base: float = 0.0012
    noise_quad: float = 0.0019
    #: standard deviations of the pair's combined depth noise that a contact gap may hide
    noise_sigmas: float = 2.0

    # ---- contact and static spatial relations ----------------------------------------------------
    #: surfaces closer than this (plus the measurement's own uncertainty) touch
    contact_gap: float = 0.005
    #: on: touching, i's centre higher, and i's bottom at least this far up j's height (a share of j's)
    on_rise: float = 0.5
    #: above / below: footprints overlap and one lies wholly higher than the other (less this slack, m)
    above_slack: float = 0.01
    #: inside: the share of i's box within j's, and j's volume at least this many times i's
    inside_share: float = 0.85
    inside_larger: float = 1.5
    #: point-to-point gaps are computed for pairs whose bounds come within this many metres (others:
    #: the bounds' gap, a lower bound that decides contact the same way)
    around_gap: float = 0.08
    #: around: the two objects' centres within this many metres (near as wholes, as eSEC's around)
    around_dist: float = 0.12

    # ---- dynamic spatial relations (over PerceptionConfig.window) -----------------------------------
    #: an object moves above this speed, m/s, and rests again below half of it
    move_speed: float = 0.04
    #: the pair's centre distance changes at least this fast, m/s
    approach_speed: float = 0.05
    #: two moving objects move together below this relative speed, m/s, plus together_share of the
    #: faster one's speed: what is seen of a moving object changes as it moves (a hand's fingers
    #: close over a held puck, its near face turns), so its centre's velocity errs by a share of it
    together_speed: float = 0.04
    together_share: float = 0.1
    #: a surface (a table, a counter) is wider than anything handled on it: the smaller side of its
    #: footprint at least this many metres (the median over the recording); DSR against it follows
    #: the height over it alone
    surface_width: float = 0.6

    # ---- the support plane (without a given up) ------------------------------------------------------
    ransac_points: int = 2000
    ransac_iterations: int = 96
    ransac_threshold: float = 0.01

    #: the 2D rules' confidences are scaled by this where a recording with depth lacks it for a pair
    fallback: float = 0.8

    def __post_init__(self) -> None:
        check_ranges(self, ("inner", "on_rise", "inside_share", "fallback"))

    def noise(self, z):
        """sigma of a depth reading at z metres."""
        return self.noise_base + self.noise_quad * (z - 0.4) ** 2


DEFAULT_3D = Config3D()
