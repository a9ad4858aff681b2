"""Deterministic, confidence-aware relations for every ordered pair and frame (paper, section 3.4).

All three relations are computed on (T, M, M) arrays at once: pair quantities broadcast
``a[:, :, None]`` against ``a[:, None, :]``; the only loop is over frames, for the
hysteresis of "moving", vectorised over tracks. A value is an index into
``kb.vocabulary.RELATION_VALUES[type]`` (the last, UNK, where either object is not observed).

Confidence (the paper's p^theta): min(s_i, s_j) * g, with g in [0.5, 1] the geometric or
motion support of the chosen value: 0.5 exactly at the threshold that separates it from its
neighbour, 1 once the measurement is a full threshold-width past it.

Contact: boxes (or masks, where both have one) within `contact_gap` of each other touch.
SSR, in the paper's priority inside > on > above/below > around, `none` where nothing holds:
  inside   the share of i (mask, else box) inside j >= inside_share, j clearly larger;
  on       columns overlap, i's lower edge within on_tolerance of j's upper edge;
  above    columns overlap, i's centre higher than j's by vertical_offset mean heights (below: mirror);
  around   overlapping or closer than around_gap.
Large support surfaces (a box over surface_area of the frame: a table, a board) are treated
apart, because an object resting on a table and one lifted over it both lie inside its box:
an object whose lower edge lies within the surface is resting on it (contact T, ssr on)
unless a hand touches it while it moves (it is carried: contact N, ssr above); a hand over
a surface is above it, and in contact UNK (boxes cannot tell). Masks decide contact and
containment between other objects, never with a surface: its mask has a hole wherever
something is in front of it, so it touches everything in front of it.
DSR over a window of `window` seconds, from the signed change of the centroids' distance
(in the pair's size) and the objects' speeds (in their own sizes per second):
  moving_together        both move (hysteresis) with relative speed below together_speed;
  fixed_moving_together  the same in contact, between two objects neither of which is a hand;
  getting_close / moving_apart   the distance shrinks / grows faster than approach_speed;
  halting_together       touching and at rest relative to each other, within halt_time after
                         approaching or moving together, and as long as that lasts;
  stable                 otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kb.vocabulary import RELATION_VALUES
from perception.config import DEFAULT_CONFIG, PerceptionConfig
from perception.tracks import Tracks

CONTACT = {v: i for i, v in enumerate(RELATION_VALUES["contact"])}
SSR = {v: i for i, v in enumerate(RELATION_VALUES["ssr"])}
DSR = {v: i for i, v in enumerate(RELATION_VALUES["dsr"])}


@dataclass
class Relations:
    """Per type, (T, M, M) value indices and confidences; row i, column j is the pair (i, j)."""

    contact: np.ndarray
    contact_conf: np.ndarray
    ssr: np.ndarray
    ssr_conf: np.ndarray
    dsr: np.ndarray
    dsr_conf: np.ndarray

    def of(self, kind: str) -> tuple[np.ndarray, np.ndarray]:
        return getattr(self, kind), getattr(self, f"{kind}_conf")


def _support(margin: np.ndarray, band: np.ndarray | float) -> np.ndarray:
    """g in [0.5, 1]: 0.5 at the threshold, 1 a full band past it."""
    return 0.5 + 0.5 * np.clip(margin / np.maximum(band, 1e-9), 0.0, 1.0)


def _lagged(a: np.ndarray, lag: int) -> np.ndarray:
    """a[t - lag] along axis 0 (NaN before the start)."""
    out = np.full_like(a, np.nan)
    if lag < len(a):
        out[lag:] = a[: len(a) - lag]
    return out


def _moving(speed: np.ndarray, threshold: float) -> np.ndarray:
    """(T, M) moving with hysteresis: starts above threshold, stops below half of it."""
    moving = np.zeros(speed.shape, bool)
    state = np.zeros(speed.shape[1], bool)
    fast, slow = speed >= threshold, ~(speed >= threshold / 2)  # NaN speed: not fast, slow
    for t in range(len(speed)):
        state = fast[t] | (state & ~slow[t])
        moving[t] = state
    return moving


def recent(flag: np.ndarray, frames: int) -> np.ndarray:
    """(T, ...) whether flag held at any of the `frames` frames before t (t excluded)."""
    c = np.cumsum(flag, axis=0, dtype=np.int32)
    before = np.concatenate([np.zeros_like(c[:1]), c[:-1]])
    start = np.concatenate([np.zeros_like(c[:frames]), c[: len(c) - frames]]) if frames < len(c) \
        else np.zeros_like(c)
    return (before - start) > 0


def halting(rest: np.ndarray, recent: np.ndarray) -> np.ndarray:
    """A pair halts together when it comes to rest, touching, soon after approaching or moving
    together, and stays so while it remains at rest and touching (a grasped object before the lift)."""
    out = np.zeros(rest.shape, bool)
    state = np.zeros(rest.shape[1:], bool)
    for t in range(len(rest)):
        state = rest[t] & (recent[t] | state)
        out[t] = state
    return out


def extract(tracks: Tracks, config: PerceptionConfig = DEFAULT_CONFIG) -> Relations:
    """Contact, SSR and DSR with confidences for every ordered pair of tracks at every frame."""
    cfg = config
    xyxy = tracks.xyxy
    x1, y1, x2, y2 = (xyxy[..., i] for i in range(4))
    w, h = x2 - x1, y2 - y1
    area = w * h
    size = np.sqrt(np.maximum(area, 1e-6))
    cx, cy = (x1 + x2) / 2, (y1 + y2) / 2
    seen = tracks.observed & (tracks.score >= cfg.min_score)
    both = seen[:, :, None] & seen[:, None, :]
    m = len(tracks.ids)
    off_diagonal = ~np.eye(m, dtype=bool)[None]
    s = np.minimum(np.minimum(tracks.score[:, :, None], tracks.score[:, None, :]), 1.0)

    def pair(a):
        return a[:, :, None], a[:, None, :]

    (ax1, bx1), (ay1, by1), (ax2, bx2), (ay2, by2) = pair(x1), pair(y1), pair(x2), pair(y2)
    (aw, bw), (ah, bh), (aa, ba), (asz, bsz) = pair(w), pair(h), pair(area), pair(size)
    ref = np.minimum(asz, bsz)
    gap = np.hypot(np.maximum(0, np.maximum(ax1, bx1) - np.minimum(ax2, bx2)),
                   np.maximum(0, np.maximum(ay1, by1) - np.minimum(ay2, by2))) / ref
    iw = np.maximum(0, np.minimum(ax2, bx2) - np.maximum(ax1, bx1))
    ih = np.maximum(0, np.minimum(ay2, by2) - np.maximum(ay1, by1))
    share_in = iw * ih / np.maximum(aa, 1e-6)                # share of i's box inside j's
    columns = iw / np.maximum(np.minimum(aw, bw), 1e-6)      # horizontal overlap, of the narrower

    surface = area >= cfg.surface_area * tracks.width * tracks.height   # (T, M)
    hand = np.broadcast_to(tracks.is_hand[None, :], seen.shape)
    a_surface, b_surface = pair(surface)
    a_hand, b_hand = pair(hand)

    # where both objects have masks, the masks decide touching and containment; not with a
    # surface, whose mask has a hole wherever something is in front of it (so it always touches)
    if tracks.mask_inside is not None:
        have = ~np.isnan(tracks.mask_inside) & ~a_surface & ~b_surface
        share_in = np.where(have, tracks.mask_inside, share_in)
        touching_mask = np.where(have, tracks.mask_touch > 0, False)
    else:
        have = touching_mask = np.zeros_like(both)

    # ---- motion ------------------------------------------------------------------------------
    fps = tracks.fps
    lag = cfg.frames(cfg.window, fps)
    dt = lag / fps
    dx, dy = cx - _lagged(cx, lag), cy - _lagged(cy, lag)
    speed = np.hypot(dx, dy) / dt / size                    # own sizes per second; NaN at the start
    moving = _moving(speed, cfg.move_speed)
    (amove, bmove) = pair(moving)

    # ---- contact -------------------------------------------------------------------------------
    boxes_touch = gap <= cfg.contact_gap
    touch = np.where(have, touching_mask, boxes_touch)
    contact_g = np.where(touch, _support(cfg.contact_gap - gap, cfg.contact_gap),
                         _support(gap - cfg.contact_gap, cfg.contact_gap))
    contact_g = np.where(have, 0.9, contact_g)  # masks that (do not) touch: strong evidence either way
    # surfaces: resting = lower edge within the surface's box, and not carried by a hand
    hand_touch = touch & a_hand & ~b_surface                           # (T, hand, object)
    held = np.any(hand_touch & both, axis=1)                           # (T, M) some hand touches it
    carried = held & moving
    edge_in = (ay2 >= by1 - cfg.on_tolerance * ah) & (ay2 <= by2) & (columns >= cfg.on_overlap)
    resting = edge_in & ~pair(carried)[0]
    on_surface = b_surface & ~a_surface & ~a_hand & ~have               # (i object, j surface)
    under_surface = np.swapaxes(on_surface, 1, 2)
    touch = np.where(on_surface, resting, np.where(under_surface, np.swapaxes(resting, 1, 2), touch))
    own_speed = pair(np.nan_to_num(speed, nan=0.0))[0]
    still = _support(cfg.move_speed - own_speed, cfg.move_speed)                 # resting: how still
    carrying = _support(own_speed - cfg.move_speed / 2, cfg.move_speed / 2)     # carried: how fast
    surface_g = np.where(resting, still, np.where(pair(carried)[0], carrying, 0.75))
    contact_g = np.where(on_surface, surface_g, np.where(under_surface, np.swapaxes(surface_g, 1, 2), contact_g))
    hand_surface = ((a_hand & b_surface) | (b_hand & a_surface)) & ~have
    contact = np.where(touch, CONTACT["T"], CONTACT["N"])
    contact_ok = both & off_diagonal & ~hand_surface
    contact = np.where(contact_ok, contact, CONTACT["UNK"]).astype(np.int8)
    contact_conf = np.where(contact_ok, s * contact_g, 0.0).astype(np.float32)

    # ---- static spatial relations ------------------------------------------------------------------
    (acy, bcy) = pair(cy)
    inside = (share_in >= cfg.inside_share) & (ba >= cfg.inside_larger * aa)
    edge = np.abs(ay2 - by1)
    on = (columns >= cfg.on_overlap) & (edge <= cfg.on_tolerance * np.minimum(ah, bh)) & (acy < bcy)
    offset = cfg.vertical_offset * (ah + bh) / 2
    above = (columns > 0) & (acy + offset <= bcy)
    below = (columns > 0) & (acy >= bcy + offset)
    around = gap <= cfg.around_gap
    # surfaces: an object is on it while resting, above it while lifted over it; a hand is above
    # it while over its region (boxes cannot tell a hand on a table); the surface sees the mirror
    over = (columns >= cfg.on_overlap) & (ay2 <= by2)
    lifted = (edge_in & ~resting) | ((ay2 < by1) & (columns >= cfg.on_overlap))
    hand_over = a_hand & b_surface & ~have
    beside = on_surface | hand_over
    mirror = np.swapaxes(beside, 1, 2)
    inside &= ~beside & ~mirror
    on = np.where(on_surface, resting, np.where(hand_over | mirror, False, on))
    above_surface = np.where(on_surface, lifted, over)
    above = np.where(beside, above_surface, np.where(mirror, False, above))
    below = np.where(mirror, np.swapaxes(np.where(on_surface, resting | lifted, over), 1, 2),
                     np.where(beside, False, below))
    around = np.where(beside | mirror, False, around)
    choice = [inside, on, above, below, around]
    values = [SSR["inside"], SSR["on"], SSR["above"], SSR["below"], SSR["around"]]
    support = [_support(share_in - cfg.inside_share, 1 - cfg.inside_share),
               np.where(on_surface | under_surface, contact_g,
                        _support(cfg.on_tolerance * np.minimum(ah, bh) - edge, cfg.on_tolerance * np.minimum(ah, bh))),
               np.where(on_surface, contact_g, np.where(beside, 0.8, _support(bcy - acy - offset, offset))),
               np.where(under_surface, contact_g, np.where(mirror, 0.8, _support(acy - bcy - offset, offset))),
               _support(cfg.around_gap - gap, cfg.around_gap)]
    ssr = np.select(choice, values, SSR["none"])
    ssr_g = np.select(choice, support, _support(gap - cfg.around_gap, cfg.around_gap))
    ssr_ok = both & off_diagonal
    ssr = np.where(ssr_ok, ssr, SSR["UNK"]).astype(np.int8)
    ssr_conf = np.where(ssr_ok, s * ssr_g, 0.0).astype(np.float32)

    # ---- dynamic spatial relations -------------------------------------------------------------------
    dist = np.hypot(cx[:, :, None] - cx[:, None, :], cy[:, :, None] - cy[:, None, :]) / ref
    rate = (dist - _lagged(dist, lag)) / dt                        # signed: < 0 getting close
    rel = np.hypot(dx[:, :, None] - dx[:, None, :], dy[:, :, None] - dy[:, None, :]) / dt / ref
    together = amove & bmove & (rel < cfg.together_speed)
    fixed = together & (contact == CONTACT["T"]) & ~a_hand & ~b_hand
    closing = rate <= -cfg.approach_speed
    apart = rate >= cfg.approach_speed
    active = closing | together
    rest = ~together & ~apart & ~closing & ((contact == CONTACT["T"]) | (gap <= cfg.contact_gap))
    halts = halting(rest, recent(active, cfg.frames(cfg.halt_time, fps)))
    choice = [fixed, together, closing, apart, halts]
    values = [DSR["fixed_moving_together"], DSR["moving_together"], DSR["getting_close"], DSR["moving_apart"],
              DSR["halting_together"]]
    a = cfg.approach_speed
    calm = _support(a - np.abs(np.nan_to_num(rate)), a)
    support = [_support(cfg.together_speed - rel, cfg.together_speed)] * 2 + \
        [_support(-rate - a, a), _support(rate - a, a), calm]
    dsr = np.select(choice, values, DSR["stable"])
    dsr_g = np.select(choice, support, calm)
    dsr_ok = both & off_diagonal & ~np.isnan(rate)
    dsr = np.where(dsr_ok, dsr, DSR["UNK"]).astype(np.int8)
    dsr_conf = np.where(dsr_ok, s * np.nan_to_num(dsr_g, nan=0.5), 0.0).astype(np.float32)
    return Relations(contact, contact_conf, ssr, ssr_conf, dsr, dsr_conf)
