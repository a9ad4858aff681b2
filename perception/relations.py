"""Deterministic, confidence-aware relations for every ordered pair and frame (paper, section 3.4).

All three relations are computed on (T, M, M) arrays at once: pair quantities broadcast
``a[:, :, None]`` against ``a[:, None, :]``; the only loop is over frames, for the
hysteresis of "moving", vectorised over tracks. A value is an index into
``kb.vocabulary.RELATION_VALUES[type]`` (the last, UNK, where either object is not observed).

Confidence (the paper's p^theta): min(s_i, s_j) * g, with g in [least_support, 1] (0.5) the
geometric or motion support of the chosen value: least_support exactly at the threshold that
separates it from its neighbour, 1 once the measurement is a full threshold-width past it.
Every threshold and fixed support is a field of `PerceptionConfig`.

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

`extract` composes the steps, each a function of what the ones before it measured:
`geometry` (boxes and masks, per object and per pair), `motion` (speeds, moving),
`surfaces` (pairs with a support surface), `contact`, `ssr`, `dsr`. Another source of
evidence (depth, say) enters by replacing or refining one step's arrays, not by editing the others.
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


def _support(margin: np.ndarray, band: np.ndarray | float, floor: float) -> np.ndarray:
    """g in [floor, 1]: floor at the threshold, 1 a full band past it."""
    return floor + (1 - floor) * np.clip(margin / np.maximum(band, 1e-9), 0.0, 1.0)


def pair(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T, M) -> the (T, M, 1) row and (T, 1, M) column views: i's and j's value for pair (i, j)."""
    return a[:, :, None], a[:, None, :]


def _swap(a: np.ndarray) -> np.ndarray:
    """The pair (j, i)'s value at (i, j)."""
    return np.swapaxes(a, 1, 2)


def _lagged(a: np.ndarray, lag: int) -> np.ndarray:
    """a[t - lag] along axis 0 (NaN before the start)."""
    out = np.full_like(a, np.nan)
    if lag < len(a):
        out[lag:] = a[: len(a) - lag]
    return out


def _moving(speed: np.ndarray, threshold: float, rest_share: float) -> np.ndarray:
    """(T, M) moving with hysteresis: starts above threshold, stops below rest_share of it."""
    moving = np.zeros(speed.shape, bool)
    state = np.zeros(speed.shape[1], bool)
    fast, slow = speed >= threshold, ~(speed >= threshold * rest_share)  # NaN speed: not fast, slow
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


@dataclass(frozen=True)
class Geometry:
    """What the relations read of the boxes and masks: (T, M) per object, (T, M, M) per ordered pair."""

    y1: np.ndarray           # (T, M) box top
    y2: np.ndarray           # (T, M) box bottom
    h: np.ndarray            # (T, M) box height
    area: np.ndarray         # (T, M) box area
    size: np.ndarray         # (T, M) sqrt(area): the unit of lengths and speeds
    cx: np.ndarray           # (T, M) box centre
    cy: np.ndarray
    hand: np.ndarray         # (T, M) the object is a hand
    surface: np.ndarray      # (T, M) the box covers surface_area of the frame
    both: np.ndarray         # (T, M, M) both observed with at least min_score
    valid: np.ndarray        # (T, M, M) both observed and i != j: where a relation is not UNK
    score: np.ndarray        # (T, M, M) min(s_i, s_j, 1)
    ref: np.ndarray          # (T, M, M) the smaller size of the two
    gap: np.ndarray          # (T, M, M) the boxes' gap in ref (0 where they overlap)
    share_in: np.ndarray     # (T, M, M) the share of i inside j (masks where they decide, else boxes)
    columns: np.ndarray      # (T, M, M) horizontal overlap, as a share of the narrower box
    masked: np.ndarray       # (T, M, M) both have masks and neither is a surface: the masks decide
    mask_touch: np.ndarray   # (T, M, M) the masks touch (False where they do not decide)


def geometry(tracks: Tracks, cfg: PerceptionConfig) -> Geometry:
    """The boxes' (and masks') measures every relation reads."""
    x1, y1, x2, y2 = (tracks.xyxy[..., i] for i in range(4))
    w, h = x2 - x1, y2 - y1
    area = w * h
    seen = tracks.seen(cfg.min_score)
    both = seen[:, :, None] & seen[:, None, :]
    m = len(tracks.ids)
    score = np.minimum(np.minimum(tracks.score[:, :, None], tracks.score[:, None, :]), 1.0)

    (ax1, bx1), (ay1, by1), (ax2, bx2), (ay2, by2) = pair(x1), pair(y1), pair(x2), pair(y2)
    size = np.sqrt(np.maximum(area, 1e-6))
    ref = np.minimum(*pair(size))
    gap = np.hypot(np.maximum(0, np.maximum(ax1, bx1) - np.minimum(ax2, bx2)),
                   np.maximum(0, np.maximum(ay1, by1) - np.minimum(ay2, by2))) / ref
    iw = np.maximum(0, np.minimum(ax2, bx2) - np.maximum(ax1, bx1))
    ih = np.maximum(0, np.minimum(ay2, by2) - np.maximum(ay1, by1))
    share_in = iw * ih / np.maximum(pair(area)[0], 1e-6)        # share of i's box inside j's
    columns = iw / np.maximum(np.minimum(*pair(w)), 1e-6)      # horizontal overlap, of the narrower

    surface = area >= cfg.surface_area * tracks.width * tracks.height
    hand = np.broadcast_to(tracks.is_hand[None, :], seen.shape)
    # where both objects have masks, the masks decide touching and containment; not with a
    # surface, whose mask has a hole wherever something is in front of it (so it always touches)
    if tracks.mask_inside is not None:
        a_surface, b_surface = pair(surface)
        masked = ~np.isnan(tracks.mask_inside) & ~a_surface & ~b_surface
        share_in = np.where(masked, tracks.mask_inside, share_in)
        mask_touch = np.where(masked, tracks.mask_touch > 0, False)
    else:
        masked = mask_touch = np.zeros_like(both)
    return Geometry(y1, y2, h, area, size, (x1 + x2) / 2, (y1 + y2) / 2, hand, surface, both,
                    both & ~np.eye(m, dtype=bool)[None], score, ref, gap, share_in, columns, masked, mask_touch)


@dataclass(frozen=True)
class Motion:
    """Each object's displacement and speed over the window, and whether it moves (hysteresis)."""

    lag: int                 # the window in frames
    dt: float                # the window in seconds
    dx: np.ndarray           # (T, M) displacement over the window; NaN in the first window
    dy: np.ndarray
    speed: np.ndarray        # (T, M) own sizes per second; NaN in the first window
    moving: np.ndarray       # (T, M) bool


def motion(tracks: Tracks, geo: Geometry, cfg: PerceptionConfig) -> Motion:
    """Speeds over the window, in own sizes per second, and moving with hysteresis."""
    lag = cfg.frames(cfg.window, tracks.fps)
    dt = lag / tracks.fps
    dx, dy = geo.cx - _lagged(geo.cx, lag), geo.cy - _lagged(geo.cy, lag)
    speed = np.hypot(dx, dy) / dt / geo.size
    return Motion(lag, dt, dx, dy, speed, _moving(speed, cfg.move_speed, cfg.rest_share))


def touching(geo: Geometry, cfg: PerceptionConfig) -> tuple[np.ndarray, np.ndarray]:
    """(T, M, M) whether the pair touches by boxes or masks, and its support, before surfaces."""
    touch = np.where(geo.masked, geo.mask_touch, geo.gap <= cfg.contact_gap)
    g = np.where(touch, _support(cfg.contact_gap - geo.gap, cfg.contact_gap, cfg.least_support),
                 _support(geo.gap - cfg.contact_gap, cfg.contact_gap, cfg.least_support))
    return touch, np.where(geo.masked, cfg.mask_support, g)


@dataclass(frozen=True)
class Surfaces:
    """The pairs of an object and a large support surface, decided apart (see the module docstring)."""

    on: np.ndarray           # (T, M, M) i an object (not a hand) and j a surface, masks not deciding
    under: np.ndarray        # (T, M, M) the mirror: i the surface, j the object
    hand_over: np.ndarray    # (T, M, M) i a hand and j a surface
    resting: np.ndarray      # (T, M, M) i's lower edge within j's box, and i not carried
    lifted: np.ndarray       # (T, M, M) i over j's box but not resting on it
    over: np.ndarray         # (T, M, M) i's columns over j's box, its lower edge above j's bottom
    support: np.ndarray      # (T, M, M) the support of i resting on j (or not)


def surfaces(geo: Geometry, mot: Motion, touch: np.ndarray, cfg: PerceptionConfig) -> Surfaces:
    """An object rests on a surface when its lower edge lies within it unless a hand carries it."""
    a_hand = pair(geo.hand)[0]
    a_surface, b_surface = pair(geo.surface)
    (ay2, by2), by1, ah = pair(geo.y2), pair(geo.y1)[1], pair(geo.h)[0]
    hand_touch = touch & a_hand & ~b_surface                           # (T, hand, object)
    held = np.any(hand_touch & geo.both, axis=1)                       # (T, M) some hand touches it
    carried = pair(held & mot.moving)[0]
    edge_in = (ay2 >= by1 - cfg.on_tolerance * ah) & (ay2 <= by2) & (geo.columns >= cfg.on_overlap)
    resting = edge_in & ~carried
    on = b_surface & ~a_surface & ~a_hand & ~geo.masked
    own_speed = pair(np.nan_to_num(mot.speed, nan=0.0))[0]
    rest_speed = cfg.move_speed * cfg.rest_share
    still = _support(cfg.move_speed - own_speed, cfg.move_speed, cfg.least_support)   # resting: how still
    carrying = _support(own_speed - rest_speed, rest_speed, cfg.least_support)         # carried: how fast
    support = np.where(resting, still, np.where(carried, carrying, cfg.off_surface_support))
    over = (geo.columns >= cfg.on_overlap) & (ay2 <= by2)
    lifted = (edge_in & ~resting) | ((ay2 < by1) & (geo.columns >= cfg.on_overlap))
    return Surfaces(on, _swap(on), a_hand & b_surface & ~geo.masked, resting, lifted, over, support)


def contact(geo: Geometry, touch: np.ndarray, g: np.ndarray, surf: Surfaces) -> tuple[np.ndarray, np.ndarray]:
    """(T, M, M) contact values and their supports: boxes or masks, and surfaces by resting.

    A hand and a surface are UNK: boxes cannot tell a hand on a table from one over it."""
    touch = np.where(surf.on, surf.resting, np.where(surf.under, _swap(surf.resting), touch))
    g = np.where(surf.on, surf.support, np.where(surf.under, _swap(surf.support), g))
    hand_surface = surf.hand_over | _swap(surf.hand_over)
    values = np.where(touch, CONTACT["T"], CONTACT["N"])
    return np.where(geo.valid & ~hand_surface, values, CONTACT["UNK"]).astype(np.int8), g


def ssr(geo: Geometry, surf: Surfaces, contact_g: np.ndarray, cfg: PerceptionConfig) -> tuple[np.ndarray, np.ndarray]:
    """(T, M, M) SSR values in the paper's priority and their supports; pairs with a surface take
    the support of their contact where the same measure (resting) decides both."""
    floor = cfg.least_support
    (aa, ba), (ah, bh), (acy, bcy) = pair(geo.area), pair(geo.h), pair(geo.cy)
    ay2, by1 = pair(geo.y2)[0], pair(geo.y1)[1]
    inside = (geo.share_in >= cfg.inside_share) & (ba >= cfg.inside_larger * aa)
    edge = np.abs(ay2 - by1)
    on = (geo.columns >= cfg.on_overlap) & (edge <= cfg.on_tolerance * np.minimum(ah, bh)) & (acy < bcy)
    offset = cfg.vertical_offset * (ah + bh) / 2
    above = (geo.columns > 0) & (acy + offset <= bcy)
    below = (geo.columns > 0) & (acy >= bcy + offset)
    around = geo.gap <= cfg.around_gap
    # surfaces: an object is on it while resting, above it while lifted over it; a hand is above
    # it while over its region; the surface sees the mirror
    beside = surf.on | surf.hand_over
    mirror = _swap(beside)
    inside &= ~beside & ~mirror
    on = np.where(surf.on, surf.resting, np.where(surf.hand_over | mirror, False, on))
    above = np.where(beside, np.where(surf.on, surf.lifted, surf.over), np.where(mirror, False, above))
    below = np.where(mirror, _swap(np.where(surf.on, surf.resting | surf.lifted, surf.over)),
                     np.where(beside, False, below))
    around = np.where(beside | mirror, False, around)
    choice = [inside, on, above, below, around]
    values = [SSR["inside"], SSR["on"], SSR["above"], SSR["below"], SSR["around"]]
    tolerance = cfg.on_tolerance * np.minimum(ah, bh)
    support = [_support(geo.share_in - cfg.inside_share, 1 - cfg.inside_share, floor),
               np.where(surf.on | surf.under, contact_g, _support(tolerance - edge, tolerance, floor)),
               np.where(surf.on, contact_g,
                        np.where(beside, cfg.hand_over_support, _support(bcy - acy - offset, offset, floor))),
               np.where(surf.under, contact_g,
                        np.where(mirror, cfg.hand_over_support, _support(acy - bcy - offset, offset, floor))),
               _support(cfg.around_gap - geo.gap, cfg.around_gap, floor)]
    values = np.select(choice, values, SSR["none"])
    g = np.select(choice, support, _support(geo.gap - cfg.around_gap, cfg.around_gap, floor))
    return np.where(geo.valid, values, SSR["UNK"]).astype(np.int8), g


def dsr(geo: Geometry, mot: Motion, in_contact: np.ndarray, fps: float,
        cfg: PerceptionConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(T, M, M) DSR values, their supports, and where they are known (both seen a window ago);
    ``in_contact`` is where the contact relation is T."""
    floor = cfg.least_support
    a_hand, b_hand = pair(geo.hand)
    amove, bmove = pair(mot.moving)
    cx, cy, dx, dy, dt = geo.cx, geo.cy, mot.dx, mot.dy, mot.dt
    dist = np.hypot(cx[:, :, None] - cx[:, None, :], cy[:, :, None] - cy[:, None, :]) / geo.ref
    rate = (dist - _lagged(dist, mot.lag)) / dt                    # signed: < 0 getting close
    rel = np.hypot(dx[:, :, None] - dx[:, None, :], dy[:, :, None] - dy[:, None, :]) / dt / geo.ref
    together = amove & bmove & (rel < cfg.together_speed)
    fixed = together & in_contact & ~a_hand & ~b_hand
    closing = rate <= -cfg.approach_speed
    apart = rate >= cfg.approach_speed
    active = closing | together
    rest = ~together & ~apart & ~closing & (in_contact | (geo.gap <= cfg.contact_gap))
    halts = halting(rest, recent(active, cfg.frames(cfg.halt_time, fps)))
    choice = [fixed, together, closing, apart, halts]
    values = [DSR["fixed_moving_together"], DSR["moving_together"], DSR["getting_close"], DSR["moving_apart"],
              DSR["halting_together"]]
    a = cfg.approach_speed
    calm = _support(a - np.abs(np.nan_to_num(rate)), a, floor)
    support = [_support(cfg.together_speed - rel, cfg.together_speed, floor)] * 2 + \
        [_support(-rate - a, a, floor), _support(rate - a, a, floor), calm]
    values = np.select(choice, values, DSR["stable"])
    g = np.nan_to_num(np.select(choice, support, calm), nan=floor)
    known = geo.valid & ~np.isnan(rate)
    return np.where(known, values, DSR["UNK"]).astype(np.int8), g, known


def _confidence(score: np.ndarray, g: np.ndarray, known: np.ndarray) -> np.ndarray:
    """The paper's p^theta, min(s_i, s_j) * g, where the relation is known (0 where UNK)."""
    return np.where(known, score * g, 0.0).astype(np.float32)


def extract(tracks: Tracks, config: PerceptionConfig = DEFAULT_CONFIG) -> Relations:
    """Contact, SSR and DSR with confidences for every ordered pair of tracks at every frame."""
    geo = geometry(tracks, config)
    mot = motion(tracks, geo, config)
    touch, touch_g = touching(geo, config)
    surf = surfaces(geo, mot, touch, config)
    contact_values, contact_g = contact(geo, touch, touch_g, surf)
    ssr_values, ssr_g = ssr(geo, surf, contact_g, config)
    dsr_values, dsr_g, dsr_known = dsr(geo, mot, contact_values == CONTACT["T"], tracks.fps, config)
    return Relations(contact_values, _confidence(geo.score, contact_g, contact_values != CONTACT["UNK"]),
                     ssr_values, _confidence(geo.score, ssr_g, geo.valid),
                     dsr_values, _confidence(geo.score, dsr_g, dsr_known))
