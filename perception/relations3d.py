"""Metric relations where the tracks have 3D geometry (depth or 3D boxes), the 2D rules elsewhere.

    relations = with_3d(tracks, extract(tracks, config), config)   # Relations3D

Every pair and frame at once, on (T, M, M) arrays, in the gravity frame of perception.depth
(z up, metres). A cell is decided in 3D where both objects have a reading of the same kind at
that frame (DSR: also one window earlier); the other cells keep the 2D rules' values, their
confidences scaled by ``Config3D.fallback``, and ``*_from`` records per cell where a value
came from (perception.depth: NONE = the image, DEPTH, BOX3D).

  contact  the pair's gap (smallest point distance, or box distance) within contact_gap plus
           its tolerance (depth noise at both ranges, the spacing of the points compared), or,
           over a shared footprint, one's bottom level with the other's top within the same;
  SSR      in priority inside > on > above/below > around > none:
           inside   enclosed (j's points around i, perception.depth_pairs), share of i's bounds within
                    j's >= inside_share, j's volume inside_larger times i's;
           on       touching, footprints (the bounds seen from above) overlapping, i's centre higher;
                    below is its mirror;
           above    one's centre within the other's footprint, apart, i's bottom over j's top where
                    i is (less above_slack);
           around   centres within around_dist;
  DSR      from the distance and velocities of the motion centres (perception.depth_objects: sampled the
           same way at every frame; with a surface, a footprint at least surface_width wide, the
           height difference alone) over the 2D rules' window, in m/s: moving (with hysteresis)
           above move_speed; moving_together when both move with a relative speed under
           together_speed plus together_share of the faster one's speed (what is seen of a moving
           object changes as it moves: a held puck's centre drifts against the hand's);
           fixed_moving_together in contact with no hand;
           getting_close / moving_apart past approach_speed while one of them moves;
           halting_together as in 2D.

Occlusion: a rigid object (no hand) whose foot or top is hidden (perception.depth_objects: its silhouette
ends there against something nearer) has its bounds completed to its own height over the
recording (``_completed``), and a fixture, never moving, with a hidden foot stands on the highest
object under it (``_rests``).

Confidence = min(s_i, s_j) * g * q: g in [0.5, 1] the margin to the threshold (relations.py),
q = min(q_i, q_j) the objects' measurement quality (valid depth share times point count).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from perception.config import DEFAULT_CONFIG, PerceptionConfig
from perception.config3d import DEFAULT_3D, Config3D
from perception.depth import NONE
from perception.depth_objects import HIDDEN_FOOT, HIDDEN_TOP
from perception.relations import CONTACT, DSR, SSR, Relations, _moving, _support, halting, recent
from perception.tracks import Tracks

FOOT = 0.005  # m each side: a footprint's least half-width (a thin object still covers an area)


@dataclass
class Relations3D(Relations):
    """Relations with, per type, (T, M, M) int8 where each value came from (NONE: the image)."""

    contact_from: np.ndarray
    ssr_from: np.ndarray
    dsr_from: np.ndarray

    def source(self, kind: str) -> np.ndarray:
        return getattr(self, f"{kind}_from")


def _pair(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return a[:, :, None], a[:, None, :]


def _trend(a: np.ndarray, lag: int, fps: float) -> np.ndarray:
    """(T, ...) the rate of change of ``a`` per second at every frame: the least-squares slope over
    the lag + 1 frames up to it (the mean rate over the window, as the end-point difference, but
    robust to one frame's jitter: a hand covering part of a held puck moves its centre a few
    millimetres). Before the lag-th frame the first frame stands for the ones before it (the
    scene at rest until the recording starts); where the window has gaps, the end-point difference."""
    padded = np.concatenate([np.repeat(a[:1], lag, 0), a])
    steps = np.arange(lag + 1) - lag / 2
    weights = steps / (steps ** 2).sum()
    windows = np.lib.stride_tricks.sliding_window_view(padded, lag + 1, axis=0)       # (T, ..., lag + 1)
    slope = (windows @ weights) * fps
    return np.where(np.isnan(slope), (padded[lag:] - padded[:-lag]) * fps / lag, slope)


def _completed(lo: np.ndarray, hi: np.ndarray, hidden: np.ndarray, hand: np.ndarray,
               share: float = 0.9) -> tuple[np.ndarray, np.ndarray]:
    """The bounds with a hidden foot or top (perception.depth_objects: something nearer cuts the object's
    silhouette off there) moved out to the object's own height, a rigid object's, which does not
    change: the ``share`` quantile of its visible heights over the recording (occlusion only
    shortens it). A hand changes shape, and is left as seen."""
    heights = hi[..., 2] - lo[..., 2]
    height = np.full(lo.shape[1], np.nan)
    seen = np.isfinite(heights).any(0) & ~hand
    if seen.any():
        height[seen] = np.nanquantile(heights[:, seen], share, axis=0)
    foot, top = (hidden & HIDDEN_FOOT) > 0, (hidden & HIDDEN_TOP) > 0
    lo, hi = lo.copy(), hi.copy()
    lo[..., 2] = np.where(foot & ~top & ~np.isnan(height), np.fmin(lo[..., 2], hi[..., 2] - height), lo[..., 2])
    hi[..., 2] = np.where(top & ~foot & ~np.isnan(height), np.fmax(hi[..., 2], lo[..., 2] + height), hi[..., 2])
    return lo, hi


def _surfaces(space, kind: np.ndarray, cfg: Config3D) -> np.ndarray:
    """(M,) the tracks that are surfaces: the smaller side of the footprint at least surface_width,
    in the median over the frames with 3D geometry."""
    extent = np.where((kind != NONE)[..., None], space.hi - space.lo, np.nan)               # (T, M, 3)
    with warnings.catch_warnings():  # a track never measured in 3D: NaN, no surface
        warnings.simplefilter("ignore", RuntimeWarning)
        width = np.nanmedian(np.minimum(extent[..., 0], extent[..., 1]), axis=0)
    return np.nan_to_num(width) >= cfg.surface_width


def _rests(clearance: np.ndarray, over: np.ndarray, hand: np.ndarray, space, kind: np.ndarray, fps: float,
           config: PerceptionConfig, cfg: Config3D) -> np.ndarray:
    """``clearance`` (i's bottom over j's top) set to 0 where i stands on j unseen: i is no hand,
    its foot is hidden (perception.depth_objects.HIDDEN_FOOT: something in front cuts it off), it never
    moves in the recording (its centre slower than move_speed over every window, as in DSR), and
    j is the highest of the objects under it. Gravity: a fixture stands on what is beneath it,
    and where its foot cannot be seen (a basket's pole behind the table's rim) that is the best
    reading of where it ends. An object that moves may hang on a hinge or in a hand (a door over
    the table), and one with its foot in view keeps its measured clearance."""
    lag = config.frames(config.window, fps)
    centre = np.where((kind != NONE)[..., None], space.motion, np.nan)
    moves = _moving(np.linalg.norm(_trend(centre, lag, fps), axis=-1), cfg.move_speed, config.rest_share)
    still = ~(moves & (kind != NONE)).any(0)[None]                  # never moving while seen: a fixture
    standing = still & ~hand & ((space.hidden & HIDDEN_FOOT) > 0) & (kind != NONE)             # (T, M)
    under = over & (clearance >= 0) & ~np.isnan(space.top)                                    # j below i
    height = np.where(under, space.top, -np.inf)
    support = under & (height >= height.max(-1, keepdims=True))
    return np.where(standing[..., None] & support, 0.0, clearance)


def with_3d(tracks: Tracks, flat: Relations, config: PerceptionConfig = DEFAULT_CONFIG,
            config3d: Config3D = DEFAULT_3D) -> Relations | Relations3D:
    """``flat`` (the 2D rules' relations) with every cell that has 3D geometry decided in 3D."""
    space = tracks.space
    if space is None:
        return flat

    def support_of(margin, band):
        return _support(margin, band, config.least_support)
    cfg = config3d
    t, m = tracks.score.shape
    seen = tracks.seen(config.min_score)
    kind = np.where(seen, space.kind, NONE)
    ak, bk = _pair(kind)
    off = ~np.eye(m, dtype=bool)[None]
    both = (ak != NONE) & (ak == bk) & off
    s = np.minimum(*_pair(np.minimum(tracks.score, 1.0)))
    q = np.minimum(*_pair(space.quality))
    weight = s * q

    # ---- contact -------------------------------------------------------------------------------
    gap = np.nan_to_num(space.gap, nan=np.inf)
    threshold = cfg.contact_gap + np.nan_to_num(space.tolerance)
    noise = np.nan_to_num(space.noise)
    hand = np.broadcast_to(tracks.is_hand[None, :], (t, m))
    lo, hi = _completed(space.lo, space.hi, space.hidden, tracks.is_hand)
    alo, blo = lo[:, :, None], lo[:, None, :]
    ahi, bhi = hi[:, :, None], hi[:, None, :]
    # i's bottom over j's top where i is (j's bounds where none of j is seen under i)
    clearance = alo[..., 2] - np.where(np.isnan(space.top), bhi[..., 2], space.top)
    reach = np.minimum(ahi, bhi)[..., :2] - np.maximum(alo, blo)[..., :2] + 2 * FOOT
    overlap = np.all(reach > 0, axis=-1)
    # one lies over the other where the centre of one is within the other's footprint: bounds that
    # merely overlap at a corner (a hand in front of a cabinet, each box loose about its object in
    # the camera's horizontal axes) are side by side, not one over the other
    ac = space.centre[:, :, None, :2]
    within = np.all((ac >= blo[..., :2] - FOOT) & (ac <= bhi[..., :2] + FOOT), axis=-1)
    over = within | np.swapaxes(within, 1, 2)
    clearance = _rests(clearance, over & both, hand, space, kind, tracks.fps, config, cfg)
    # stacked objects touch on faces the camera rarely sees (the cup's top under the hand): i's
    # bottom level with j's top over a shared footprint is contact too, in either order. A bottom
    # and a top are read off different faces, each at its noise and often at an edge the other
    # hides, so the pair's noise widens that test (the gap between seen surfaces, where noise only
    # lowers a smallest distance, keeps the plain threshold). What the lattice's spacing can hide
    # widens it only where j's top is read off an edge (the cup's rim under the hand): a face in view
    # (perception.depth.Geometry.top_face, the table round a window hanging 1 cm over it) gives its
    # level exactly
    lift = np.abs(clearance) - noise
    level = overlap & (lift <= np.where(space.top_face, cfg.contact_gap, threshold))
    stacked = level | np.swapaxes(level, 1, 2)
    distance = np.where(stacked, np.minimum(gap, np.minimum(lift, np.swapaxes(lift, 1, 2))), gap)
    touch = distance <= threshold
    contact = np.where(touch, CONTACT["T"], CONTACT["N"])
    contact_g = support_of(np.abs(threshold - distance), threshold + noise)

    # ---- static spatial relations --------------------------------------------------------------
    side = np.maximum(np.minimum(ahi, bhi) - np.maximum(alo, blo), 0)                 # (T, M, M, 3)
    extent = hi - lo
    volume = np.prod(np.maximum(extent, 1e-3), axis=-1)
    av, bv = _pair(volume)
    share_in = np.prod(side, axis=-1) / np.maximum(av, 1e-9)
    # a hand's height is that of its lowest part, where it grips or presses (its fingers, a gripper's
    # pads), not the middle of the wrist above them: a hand holding a cup by its sides is level with it
    (acz, bcz) = _pair(np.where(hand, lo[..., 2], space.centre[..., 2]))
    inside = space.enclosed & (share_in >= cfg.inside_share) & (bv >= cfg.inside_larger * av)
    on = touch & overlap & (acz > bcz)
    above = over & ~touch & (clearance >= -cfg.above_slack)
    below = np.swapaxes(above, 1, 2)
    under = np.swapaxes(on, 1, 2)
    # around: the two near each other as wholes, their centres within around_dist (a surface gap
    # would make a hand by a large cabinet's far corner near it)
    apart_by = np.linalg.norm(space.centre[:, :, None] - space.centre[:, None, :], axis=-1)
    around = apart_by <= cfg.around_dist
    rise = np.abs(acz - bcz)
    choice = [inside, on, under, above, below, around]
    values = [SSR["inside"], SSR["on"], SSR["below"], SSR["above"], SSR["below"], SSR["around"]]
    band = np.maximum(threshold, cfg.above_slack)
    support = [support_of(share_in - cfg.inside_share, 1 - cfg.inside_share),
               contact_g * support_of(rise, band), np.swapaxes(contact_g * support_of(rise, band), 1, 2),
               support_of(clearance + cfg.above_slack, band), np.swapaxes(support_of(clearance + cfg.above_slack, band),
                                                                        1, 2),
               support_of(cfg.around_dist - apart_by, cfg.around_dist)]
    ssr = np.select(choice, values, SSR["none"])
    ssr_g = np.select(choice, support, support_of(apart_by - cfg.around_dist, cfg.around_dist))

    # ---- dynamic spatial relations ---------------------------------------------------------------
    fps = tracks.fps
    lag = config.frames(config.window, fps)
    have = (kind != NONE)[..., None]
    centre = np.where(have, space.motion, np.nan)
    velocity = _trend(centre, lag, fps)                                              # (T, M, 3) m/s
    speed = np.linalg.norm(velocity, axis=-1)
    moving = _moving(speed, cfg.move_speed, config.rest_share)
    amove, bmove = _pair(moving)
    # against a surface the distance is the height over it: a hand moving sideways over the table
    # keeps its distance (the table's centre is far below and beyond what moves over it)
    with_surface = np.logical_or(*_pair(_surfaces(space, kind, cfg)[None]))
    dist = np.where(with_surface, np.abs(centre[:, :, None, 2] - centre[:, None, :, 2]),
                    np.linalg.norm(centre[:, :, None] - centre[:, None, :], axis=-1))
    rate = _trend(dist, lag, fps)
    rel = np.linalg.norm(velocity[:, :, None] - velocity[:, None, :], axis=-1)
    a_hand, b_hand = _pair(hand)
    merged_contact = np.where(both, contact, flat.contact)
    touching = merged_contact == CONTACT["T"]
    faster = np.maximum(*_pair(np.nan_to_num(speed)))
    together_below = cfg.together_speed + cfg.together_share * faster
    together = amove & bmove & (rel < together_below)
    fixed = together & touching & ~a_hand & ~b_hand
    a = cfg.approach_speed
    # a distance changes only when something moves: a still pair whose centres shift as a hand
    # covers one of them is not approaching
    either = amove | bmove
    closing, apart = (rate <= -a) & either, (rate >= a) & either
    rest = ~together & ~closing & ~apart & touching
    halts = halting(rest, recent(closing | together, config.frames(config.halt_time, fps)))
    dsr = np.select([fixed, together, closing, apart, halts],
                    [DSR["fixed_moving_together"], DSR["moving_together"], DSR["getting_close"],
                     DSR["moving_apart"], DSR["halting_together"]], DSR["stable"])
    calm = support_of(a - np.abs(np.nan_to_num(rate)), a)
    dsr_g = np.select([fixed | together, closing, apart], [support_of(together_below - rel, together_below),
                                                           support_of(-rate - a, a), support_of(rate - a, a)], calm)
    moved = both & ~np.isnan(rate)

    def merged(use, value, g, old, old_conf):
        fallback = np.where(old_conf > 0, old_conf * cfg.fallback, 0.0)
        return (np.where(use, value, old).astype(np.int8),
                np.where(use, weight * np.nan_to_num(g, nan=0.5), fallback).astype(np.float32),
                np.where(use, ak, NONE).astype(np.int8))

    c, cc, cf = merged(both, contact, contact_g, flat.contact, flat.contact_conf)
    r, rc, rf = merged(both, ssr, ssr_g, flat.ssr, flat.ssr_conf)
    d, dc, df = merged(moved, dsr, dsr_g, flat.dsr, flat.dsr_conf)
    return Relations3D(c, cc, r, rc, d, dc, cf, rf, df)
