"""Ground-truth relations of a Meta-World episode, from the simulator (experiment 0 and the GT path).

The simulator knows what the camera can only suggest: which bodies touch (MuJoCo's contact
list) and where everything is in 3D. From them this module derives the three relation types
in perception's format (``perception.relations.Relations``, (T, M, M) value indices), with
confidence 1, for the tracks of the episode's ground-truth detections:

* contact   T where MuJoCo reports a contact between the two entities (dist <= 1 mm), else N;
            and for two entities with parts fixed to the world (drawer-open's cabinet, the coffee
            machine's body, the basket, the table) T where those parts' collision geoms come within
            that 1 mm (``mj_geomDistance`` at the episode's reset, ``fixed_contacts``): MuJoCo never
            tests such bodies against each other (bodies with the same weld are filtered before
            collision), so its contact list is silent about them, not a measurement that they are
            apart (the cabinet stands 2 cm into the table top: distance -0.02 m at seed 0);
* SSR       in contact: ``on`` for the higher of the two, ``below`` for the lower; apart:
            ``above`` / ``below`` where one is over the other (horizontal distance under
            OVER_RADIUS, or the centre of one over the other's footprint, and height difference
            over ABOVE_HEIGHT), ``around`` within AROUND_DIST, else ``none``. The footprint is the
            horizontal extent of an entity's collision geoms at that frame (``replayed_footprints``:
            the cache holds no poses, so the episode is replayed without rendering): a hand 16 cm
            from the centre of a 35 cm deep button box, over its top, is over it, which the radius
            alone, right for a puck, denies. The table is an extended surface: everything is over it;
* DSR       from the 3D centre distance (with the table, a surface, the height difference alone:
            a hand moving sideways over it neither approaches it nor moves away, and the table
            body's centre lies far below and beyond its top) over perception's trend window: ``getting_close`` /
            ``moving_apart`` where it changes faster than APPROACH_SPEED, ``moving_together``
            where both move (faster than MOVE_SPEED) with a relative speed under
            TOGETHER_SPEED (``fixed_moving_together`` where they also touch and neither is the
            hand), ``halting_together`` where a touching pair comes to rest within perception's
            halt_time of approaching or moving together (and while it stays so), else ``stable``.

Speeds are in m/s, distances in metres; they are this module's definitions, not tuned on
the results. Not derived: ``inside`` (the simulator's centres of mass do not say whether a peg
is in its hole or a ball in its basket), so on this path insert's post-condition never holds
and experiment 0 counts a perceived ``inside`` as wrong; and, as in perception,
``fixed_moving_together`` never for a pair with the hand (so tabletop's press cannot be
completed on either path: a limit of that rule, reported, not worked around).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from evaluation.datasets import metaworld as mw
from evaluation.datasets.metaworld import Episode
from perception.config import DEFAULT_CONFIG, PerceptionConfig
from perception.relations import CONTACT, DSR, SSR, Relations, halting, recent
from perception.tracks import Tracks

OVER_RADIUS = 0.06   # m: one entity is over the other within this horizontal distance
ABOVE_HEIGHT = 0.02  # m: and at least this much higher
AROUND_DIST = 0.12   # m: near each other
MOVE_SPEED = 0.03    # m/s: an entity moves above this speed
APPROACH_SPEED = 0.05  # m/s: the distance of a pair changes at least this fast
TOGETHER_SPEED = 0.03  # m/s: two moving entities move together below this relative speed
SURFACES = frozenset({"table"})
REPLAY_TOLERANCE = 1e-4  # m: a replayed episode's entity positions agree with the recorded ones within this
CONTACT_DIST = 1e-3  # m: MuJoCo's contacts are read at dist <= 1 mm (evaluation.datasets.metaworld)


@lru_cache(maxsize=64)
def fixed_contacts(task: str, seed: int) -> tuple[frozenset[tuple[str, str]], dict[str, tuple[float, ...]]]:
    """The pairs (sorted names) of ``task``'s entities whose parts fixed to the world have collision
    geoms within CONTACT_DIST of each other after the episode's seeded reset, and the centres
    (metres) there of the entities wholly fixed.

    Fixed bodies do not move, so one reset answers for every frame. This builds the same seeded
    environment as the recording (the cabinet's place on the table is drawn from the seed); the
    caller checks the centres against the episode's recorded positions."""
    mujoco, _, envs = mw._import()
    spec = mw.TASKS[task]
    env = envs[f"{spec.env}-goal-observable"](seed=seed)
    try:
        env.reset()
        model, data = env.model, env.data
        mujoco.mj_forward(model, data)
        names = ["hand", *spec.objects, "table"]
        bodies = [mw.HAND_BODIES, *(b for _, b in spec.objects.values()), mw.TABLE_BODIES]
        body_entity = mw._body_entities(model, bodies)
        collides = (model.geom_contype > 0) | (model.geom_conaffinity > 0)
        geoms = [np.flatnonzero(collides & (body_entity[model.geom_bodyid] == k)) for k in range(len(names))]
        # the bodies MuJoCo never tests against each other: those welded to the world (an entity
        # may hold some on joints too: the coffee machine's button, tested as usual)
        static = model.body_weldid[model.geom_bodyid] == 0
        fixed = [k for k in range(len(names)) if (static & (body_entity[model.geom_bodyid] == k)).any()]
        out = set()
        centres = {names[k]: tuple(float(v) for v in data.xipos[(body_entity == k) & (model.body_mass > 0)].mean(0))
                   for k in fixed if (model.body_weldid[body_entity == k] == 0).all()
                   and ((body_entity == k) & (model.body_mass > 0)).any()}
        for n, a in enumerate(fixed):
            for b in fixed[n + 1:]:
                if any(mujoco.mj_geomDistance(model, data, int(x), int(y), 2 * CONTACT_DIST, None) <= CONTACT_DIST
                       for x in geoms[a][static[geoms[a]]] for y in geoms[b][static[geoms[b]]]):
                    out.add(tuple(sorted((names[a], names[b]))))
        return frozenset(out), centres
    finally:
        env.close()


@lru_cache(maxsize=8)
def _replay(task: str, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Per recorded frame, (F, E, 4) the entities' footprints and (F, E, 3) their positions, in the
    order hand, the task's objects, table, from the episode run again without rendering."""
    spec = mw.TASKS[task]
    _, _, _, _, _, trace, _, _ = mw._simulate(spec, seed, (320, 240), mw.MAX_STEPS, "front", render=False)
    picked = slice(None, None, mw.FRAME_STRIDE)
    return np.array(trace["footprints"])[picked], np.array(trace["positions"])[picked]


def replayed_footprints(episode: Episode) -> dict[str, np.ndarray]:
    """Per entity, (F, 4) the horizontal extent [x0, y0, x1, y1] of its collision geoms at every
    frame of ``episode`` (metaworld.footprints), from the episode replayed: MuJoCo is
    deterministic, and the replay is checked against the recorded positions (a recording made
    otherwise, with other steps or another version, is refused rather than misread)."""
    feet, positions = _replay(episode.task, episode.seed)
    names = ["hand", *mw.TASKS[episode.task].objects, "table"]
    recorded = np.stack([episode.positions[n] for n in names], 1)
    if positions.shape != recorded.shape or np.abs(positions - recorded).max() > REPLAY_TOLERANCE:
        raise ValueError(f"{episode.task} seed {episode.seed}: the replayed episode does not follow the "
                         "recorded one (other steps, or another Meta-World or MuJoCo version)")
    return {n: feet[:, k] for k, n in enumerate(names)}


def _trend_distance(pos: np.ndarray, surface: np.ndarray) -> np.ndarray:
    """(T, M, M) the distance DSR follows: between the centres, and for a pair with a surface
    the height difference alone (vertical, axis 2)."""
    with_surface = surface[None, :, None] | surface[None, None, :]
    height = np.abs(pos[:, :, None, 2] - pos[:, None, :, 2])
    return np.where(with_surface, height, np.linalg.norm(pos[:, :, None] - pos[:, None, :], axis=-1))


def ground_truth(episode: Episode, tracks: Tracks, config: PerceptionConfig = DEFAULT_CONFIG) -> Relations:
    """The simulator's relations for ``tracks`` (whose ids are the episode's entity names)."""
    frames = tracks.frames
    names = list(tracks.ids)
    m, t = len(names), len(frames)
    pos = np.stack([episode.positions[n][frames] for n in names], axis=1)          # (T, M, 3)
    touching = np.zeros((t, m, m), bool)
    index = {n: j for j, n in enumerate(names)}
    fixed, centres = fixed_contacts(episode.task, episode.seed)
    for name, centre in centres.items():
        if name in episode.positions and np.abs(episode.positions[name][0] - centre).max() > CONTACT_DIST:
            raise ValueError(f"{episode.task} seed {episode.seed}: the fixed entity {name!r} is at "
                             f"{np.round(centre, 4).tolist()} after a seeded reset, recorded at "
                             f"{np.round(episode.positions[name][0], 4).tolist()}: not the recorded scene")
    for row, f in enumerate(frames):
        for a, b in episode.contacts[f] | fixed:
            if a in index and b in index:
                touching[row, index[a], index[b]] = touching[row, index[b], index[a]] = True
    off = ~np.eye(m, dtype=bool)[None]
    surface = np.array([tracks.category[j] in SURFACES for j in range(m)])

    contact = np.where(touching, CONTACT["T"], CONTACT["N"])

    dz = pos[:, :, None, 2] - pos[:, None, :, 2]                                   # (T, M, M) a above b > 0
    horizontal = np.linalg.norm(pos[:, :, None, :2] - pos[:, None, :, :2], axis=-1)
    horizontal = np.where(surface[None, :, None] | surface[None, None, :], 0.0, horizontal)
    distance = np.linalg.norm(pos[:, :, None] - pos[:, None, :], axis=-1)
    feet = replayed_footprints(episode)
    foot = np.stack([feet[n][frames] for n in names], axis=1)                      # (T, M, 4)
    within = np.all((pos[:, :, None, :2] >= foot[:, None, :, :2]) & (pos[:, :, None, :2] <= foot[:, None, :, 2:]), -1)
    over = (horizontal <= OVER_RADIUS) | within | np.swapaxes(within, 1, 2)
    ssr = np.select([touching & (dz > 0), touching & (dz <= 0),
                     over & (dz >= ABOVE_HEIGHT), over & (dz <= -ABOVE_HEIGHT),
                     distance <= AROUND_DIST],
                    [SSR["on"], SSR["below"], SSR["above"], SSR["below"], SSR["around"]], SSR["none"])

    lag = max(1, config.frames(config.window, tracks.fps))
    dt = lag / tracks.fps
    past = np.concatenate([np.repeat(pos[:1], lag, 0), pos[:-lag]])[:t]
    velocity = (pos - past) / dt                                                   # (T, M, 3)
    moving = np.linalg.norm(velocity, axis=-1) > MOVE_SPEED
    # DSR against an extended surface is the height over it: a hand moving sideways over the table
    # neither approaches it nor moves away (its body's centre is far below and beyond the top)
    rate = (_trend_distance(pos, surface) - _trend_distance(past, surface)) / dt
    relative = np.linalg.norm(velocity[:, :, None] - velocity[:, None, :], axis=-1)
    together = moving[:, :, None] & moving[:, None, :] & (relative < TOGETHER_SPEED)
    hand = np.asarray(tracks.is_hand)
    fixed = together & touching & ~hand[None, :, None] & ~hand[None, None, :]
    closing, apart = rate <= -APPROACH_SPEED, rate >= APPROACH_SPEED
    rest = ~together & ~closing & ~apart & touching
    halts = halting(rest, recent(closing | together, config.frames(config.halt_time, tracks.fps)))
    dsr = np.select([fixed, together, closing, apart, halts],
                    [DSR["fixed_moving_together"], DSR["moving_together"], DSR["getting_close"],
                     DSR["moving_apart"], DSR["halting_together"]], DSR["stable"])

    certain = np.broadcast_to(off, (t, m, m)).astype(np.float32)  # confidence 1, 0 on the diagonal

    def typed(values: np.ndarray, unknown: int) -> tuple[np.ndarray, np.ndarray]:
        return np.where(off, values, unknown).astype(np.int8), certain

    (c, cc), (s, sc), (d, dc) = typed(contact, CONTACT["UNK"]), typed(ssr, SSR["UNK"]), typed(dsr, DSR["UNK"])
    return Relations(c, cc, s, sc, d, dc)
