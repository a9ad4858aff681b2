"""Meta-World expert episodes as perception input, with simulator ground truth (issue 6, data sets).

    episode = record_episode("pick-place", seed=0)     # cached under $XDG_CACHE_HOME/esec-lam/metaworld/
    chain = perception.perceive.perceive(episode.recording)
    episode.phases[i], episode.contacts[i], episode.positions["puck"][i]

An episode is the task's stock scripted policy (``metaworld.policies``) run on the
goal-observable environment seeded with ``seed`` until the task is done (Meta-World's
``success``; pick-place: the puck back on the table at the goal), at most ``steps`` control
steps, followed by a scripted tail: *release* (gripper opened, hand still, RELEASE_STEPS;
only where the closed gripper touches the target) and *retreat* (hand up and back, RETREAT_STEPS). The stock
pick-place goal floats in the air and its policy never lets go, so for pick-place the goal is
moved onto the table, the hand's lowest mocap height (0.05 m, which keeps a held puck 1.7 cm
up) is lowered to the table, and the policy goes up, across at 0.1 m and down onto the goal.

Per frame (every FRAME_STRIDE-th control step of 12.5 ms: 40 frames per simulated second):
  frames     RGB (H, W, 3) uint8 from ``camera``: "front" (default; a free camera in front and
             to the left of the robot, looking down 30 degrees at the table) or a camera of the
             model ("corner", rotated 180 degrees because it is mounted upside down, "topview", ...)
  depth      (H, W) float32 metres from MuJoCo's depth rendering (NaN where nothing is, beyond the
             far plane), registered to the frames; ``intrinsics``: the pinhole camera (fovy of the
             camera, square pixels, centred) with the world's up in camera coordinates;
             ``rgbd_recording`` is the recording with both attached (the evaluation's rgbd path)
  recording  Detections from MuJoCo's segmentation rendering: geom -> body -> entity (a body
             belongs to the entity of its nearest listed ancestor), one row per entity with at
             least MIN_PIXELS pixels: box [x1, y1, x2, y2) in pixels, mask, category, track = the
             entity's name, confidence 1. Entities: "hand" (the gripper: hand, claws and pads;
             category gripper, the knowledge base's manipulator), the task's objects (TASKS), "table"
             (table top and rim). The arm and the background are not entities.
  contacts   the entity pairs (sorted names) with a contact in ``data.contact`` (dist <= 1 mm)
  positions  entity centres, metres, world frame: the hand is Meta-World's tcp_center (between
             the pads), any other entity the mean centre of mass of its bodies
  phases     the primitive the expert performs, from the simulator state (evaluation.datasets.metaworld_phases)
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from evaluation.datasets.metaworld_phases import expert_phases
from kb.errors import PerceptionError
from perception.camera import Camera
from perception.config3d import DEFAULT_3D, Config3D
from perception.detections import Detections, Frame, Recording

VERSION = 2  # 2: depth and intrinsics recorded
INSTALL = "pip install metaworld==3.1.1"
FRAME_STRIDE = 2
MAX_STEPS = 250
RELEASE_STEPS, RETREAT_STEPS = 10, 30
MIN_PIXELS = 4
GRIPPER = "gripper"  # the category of the entity "hand"
FRONT = {"lookat": (0.0, 0.65, 0.12), "azimuth": -60.0, "elevation": -30.0, "distance": 1.2}
UPSIDE_DOWN = {"corner"}


#: the metric relations' settings for MuJoCo's rendered depth, which is exact: no sensor noise (the
#: default models a structured-light sensor's, which would widen every stacked-contact test by 7 mm)
RENDERED_DEPTH: Config3D = replace(DEFAULT_3D, noise_base=0.0, noise_quad=0.0)


def cache_dir() -> Path:
    """``$ESEC_LAM_CACHE/metaworld``, else the user cache (``$XDG_CACHE_HOME`` or ``~/.cache``)/esec-lam/metaworld."""
    user_cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return Path(os.environ.get("ESEC_LAM_CACHE") or user_cache / "esec-lam") / "metaworld"


# headless rendering (osmesa also works where libosmesa6 is installed). MuJoCo reads this when it
# is first imported, so it is set when this module is, before anything imports mujoco or metaworld.
os.environ.setdefault("MUJOCO_GL", "egl")
_RENDER_FAILED: list[str] = []  # why MuJoCo could not render in this process, once it could not


def _peg_aligned(o: dict) -> bool:
    """peg-insert-side's policy starts its insert stroke once the peg is level with the hole."""
    return bool(np.linalg.norm(o["peg_pos"][1:] - [o["goal_pos"][1], 0.16]) <= 0.03)


class DataMissing(PerceptionError):
    """A data set or the software that produces it is not available here (the message says how to get it)."""


@dataclass(frozen=True)
class TaskSpec:
    """A Meta-World task: its environment, its objects as {entity: (category, bodies)}, how phases are read."""

    env: str
    kind: str                 # "free" (a loose object), "articulated" (a part on a joint), "reach"
    target: str               # the entity the expert acts on
    objects: dict[str, tuple[str, tuple[str, ...]]]
    action: str | None = None     # articulated: the primitive while the part moves (open, close, press)
    recipient: str | None = None  # free: touching it while held is insert
    #: free: the policy's own test, on its parsed observation, for its insert stroke
    inserting: Callable[[dict], bool] | None = None
    place_on_table: bool = False


HAND_BODIES = ("right_hand",)  # the end link, which carries the gripper (hand, claws, pads)
TABLE_BODIES = ("tablelink", "RetainingWall")
TASKS: dict[str, TaskSpec] = {
    "reach": TaskSpec("reach-v3", "reach", "puck", {"puck": ("puck", ("obj",))}),
    "push": TaskSpec("push-v3", "free", "puck", {"puck": ("puck", ("obj",))}),
    "pick-place": TaskSpec("pick-place-v3", "free", "puck", {"puck": ("puck", ("obj",))}, place_on_table=True),
    "sweep": TaskSpec("sweep-v3", "free", "block", {"block": ("block", ("obj",))}),
    "coffee-push": TaskSpec("coffee-push-v3", "free", "mug", {"mug": ("mug", ("obj",)),
                                                              "coffee_machine": ("object", ("coffee_machine",))}),
    "basketball": TaskSpec("basketball-v3", "free", "ball", {"ball": ("ball", ("bsktball",)),
                                                             "basket": ("basket", ("basket_goal",))}),
    "peg-insert-side": TaskSpec("peg-insert-side-v3", "free", "peg", {"peg": ("peg", ("peg",)),
                                                                      "box": ("box", ("box",))}, recipient="box",
                                inserting=_peg_aligned),
    "drawer-open": TaskSpec("drawer-open-v3", "articulated", "drawer",
                            {"drawer": ("drawer", ("drawer_link",)), "cabinet": ("object", ("drawer",))}, "open"),
    "drawer-close": TaskSpec("drawer-close-v3", "articulated", "drawer",
                             {"drawer": ("drawer", ("drawer_link",)), "cabinet": ("object", ("drawer",))}, "close"),
    "door-open": TaskSpec("door-open-v3", "articulated", "door",
                          {"door": ("door", ("door_link",)), "frame": ("object", ("door",))}, "open"),
    "window-open": TaskSpec("window-open-v3", "articulated", "window",
                            {"window": ("window", ("windowb_a",)), "frame": ("object", ("window",))}, "open"),
    "button-press-topdown": TaskSpec("button-press-topdown-v3", "articulated", "button",
                                     {"button": ("button", ("button",)),
                                      "button_box": ("button_box", ("box",))}, "press"),
}


@dataclass
class Episode:
    task: str
    seed: int
    recording: Recording
    frames: list[np.ndarray]                      # RGB (H, W, 3) uint8
    contacts: list[set[tuple[str, str]]]
    positions: dict[str, np.ndarray]              # entity -> (F, 3)
    phases: list[str]
    success: bool
    entities: dict[str, str] = field(default_factory=dict)   # entity -> category
    camera: str = "front"
    depth: list[np.ndarray] = field(default_factory=list)     # (H, W) float32 metres, NaN: nothing
    intrinsics: Camera | None = None

    @property
    def rgbd_recording(self) -> Recording:
        """The ground-truth detections with the depth frames and the camera attached."""
        rec = self.recording
        frames = [Frame(f.index, f.detections, f.time, d) for f, d in zip(rec.frames, self.depth, strict=True)]
        return Recording(rec.width, rec.height, frames, rec.fps, rec.domain, self.intrinsics)

    @property
    def fps(self) -> float:
        return float(self.recording.fps)

    def write_video(self, path: str | Path) -> Path:
        from perception.video import write_video
        return write_video(path, (f[..., ::-1] for f in self.frames), self.fps)


def _import():
    try:
        import metaworld  # noqa: F401
        import mujoco
        from metaworld import policies
        from metaworld.env_dict import ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE
    except ImportError as exc:
        raise DataMissing(f"Meta-World is not installed ({exc}); install it with `{INSTALL}`") from exc
    return mujoco, policies, ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE


def _body_entities(model, bodies: list[tuple[str, ...]]) -> np.ndarray:
    """(nbody,) entity index of every body (-1: none): that of its nearest listed ancestor."""
    listed = {b: k for k, group in enumerate(bodies) for b in group}
    body_entity = np.full(model.nbody, -1, np.int16)
    for b in range(1, model.nbody):  # parents come before their children in MuJoCo's body order
        name = model.body(b).name
        body_entity[b] = listed.get(name, body_entity[model.body_parentid[b]])
    return body_entity


def boxes_from_labels(labels: np.ndarray, names: list[str], categories: list[str]) -> Detections:
    """The Detections of a (H, W) entity label image (-1: no entity), vectorised over pixels."""
    h, w = labels.shape
    masks = labels[None] == np.arange(len(names), dtype=labels.dtype)[:, None, None]
    present = masks.sum((1, 2)) >= MIN_PIXELS
    masks = masks[present]
    rows, cols = masks.any(2), masks.any(1)
    x1, x2 = cols.argmax(1), w - cols[:, ::-1].argmax(1)
    y1, y2 = rows.argmax(1), h - rows[:, ::-1].argmax(1)
    keep = np.flatnonzero(present)
    return Detections(np.stack([x1, y1, x2, y2], 1), np.ones(len(keep)), np.asarray(categories)[keep],
                      np.asarray(names)[keep], mask=masks)


class _PlaceOnTable:
    """The stock pick-place policy, but up, across at 0.1 m and down onto a goal that lies on the table."""

    def __init__(self, policy, goal: np.ndarray):
        self.policy, self.goal = policy, np.asarray(goal, float)  # the observation clips the goal's z to 0.05

    def get_action(self, obs: np.ndarray) -> np.ndarray:
        o = self.policy._parse_obs(obs)
        hand, puck, goal = o["hand_pos"], o["puck_pos"], self.goal
        target = type(self.policy)._desired_pos(o)
        if np.array_equal(target, o["goal_pos"]):  # the stock policy heads straight for the goal
            if np.linalg.norm(hand[:2] - goal[:2]) > 0.015:
                target = goal + [0, 0, 0.1] if hand[2] >= goal[2] + 0.08 else np.array([*hand[:2], goal[2] + 0.1])
            else:
                target = goal + [0, 0, hand[2] - puck[2]]
        return np.clip(np.append(10.0 * (target - hand), self.policy._grab_effort(o)), -1, 1)


def footprints(model, data, geom_entity: np.ndarray, entities: int) -> np.ndarray:
    """(entities, 4) the horizontal extent [x0, y0, x1, y1] (world frame, metres) of each entity's
    collision geoms (NaN: none): the boxes MuJoCo bounds each geom by (``geom_aabb``, in the geom's
    frame) turned into the world frame."""
    collides = (model.geom_contype > 0) | (model.geom_conaffinity > 0)
    out = np.full((entities, 4), np.nan)
    centre = data.geom_xpos + np.einsum("gij,gj->gi", data.geom_xmat.reshape(-1, 3, 3), model.geom_aabb[:, :3])
    half = np.einsum("gij,gj->gi", np.abs(data.geom_xmat.reshape(-1, 3, 3)), model.geom_aabb[:, 3:])
    for k in range(entities):
        g = collides & (geom_entity == k)
        if g.any():
            out[k] = [*(centre[g, :2] - half[g, :2]).min(0), *(centre[g, :2] + half[g, :2]).max(0)]
    return out


def _simulate(spec: TaskSpec, seed: int, size: tuple[int, int], steps: int, camera: str, render: bool = True):
    """Run the episode (module doc); ``render=False`` replays it without rendering (the same
    physics: rendering reads the state, it does not change it), for the state the cache lacks."""
    mujoco, policies, envs = _import()
    env = envs[f"{spec.env}-goal-observable"](seed=seed)
    if spec.place_on_table:
        env._last_rand_vec = env._last_rand_vec.copy()
        env._last_rand_vec[5] = env._last_rand_vec[2]  # goal z = the puck's resting z
        env.mocap_low = np.array([*env.mocap_low[:2], 0.0])  # at 0.05 the hand cannot set the puck down
    policy = policies.ENV_POLICY_MAP[spec.env]()
    if spec.place_on_table:
        env.reset()
        policy = _PlaceOnTable(policy, env._target_pos.copy())
    names, categories = ["hand", *spec.objects, "table"], _categories(spec)
    bodies = [HAND_BODIES, *(b for _, b in spec.objects.values()), TABLE_BODIES]
    model, data = env.model, env.data
    body_entity = _body_entities(model, bodies)
    geom_entity = body_entity[model.geom_bodyid]
    com_bodies = [np.flatnonzero((body_entity == k) & (model.body_mass > 0)) for k in range(len(names))]
    w, h = size
    model.vis.global_.offwidth, model.vis.global_.offheight = max(w, 640), max(h, 480)
    if _RENDER_FAILED:  # a second GL context after a failed one aborts the process: fail as the first did
        raise PerceptionError(_RENDER_FAILED[0])
    try:
        renderer = mujoco.Renderer(model, h, w) if render else None
    except Exception as exc:
        _RENDER_FAILED.append(f"MuJoCo cannot render here (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): {exc}; "
                              "try MUJOCO_GL=egl or MUJOCO_GL=osmesa (apt-get install libosmesa6)")
        raise PerceptionError(_RENDER_FAILED[0]) from exc
    option = mujoco.MjvOption()
    option.sitegroup[:] = 0  # goal markers and other sites are not in the scene
    cam = camera
    if camera == "front":
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:], cam.azimuth, cam.elevation, cam.distance = (FRONT["lookat"], FRONT["azimuth"],
                                                                   FRONT["elevation"], FRONT["distance"])
    rgb, labels, depths, trace = [], [], [], {"contacts": [], "positions": [], "effort": [], "tail": [], "insert": [],
                                               "camera": None, "footprints": []}
    far = 0.99 * model.vis.map.zfar * model.stat.extent
    fovy = model.vis.global_.fovy if camera == "front" else model.cam_fovy[model.camera(camera).id]

    def observe(step: int, effort: float, tail: str | None, inserting: bool = False) -> None:
        ncon = data.ncon
        pairs = geom_entity[data.contact.geom[:ncon]][data.contact.dist[:ncon] <= 1e-3]
        pairs = np.unique(np.sort(pairs[(pairs >= 0).all(1) & (pairs[:, 0] != pairs[:, 1])], 1), axis=0)
        trace["contacts"].append({tuple(sorted((names[a], names[b]))) for a, b in pairs})
        trace["positions"].append([env.tcp_center if k == 0 else data.xipos[com_bodies[k]].mean(0)
                                   for k in range(len(names))])
        trace["effort"].append(effort)
        trace["tail"].append(tail)
        trace["insert"].append(inserting)
        trace["footprints"].append(footprints(model, data, geom_entity, len(names)))
        if step % FRAME_STRIDE or renderer is None:
            return
        renderer.update_scene(data, camera=cam, scene_option=option)
        image = renderer.render().copy()
        renderer.enable_segmentation_rendering()
        seg = renderer.render()
        renderer.disable_segmentation_rendering()
        renderer.enable_depth_rendering()
        depth = renderer.render().copy()
        renderer.disable_depth_rendering()
        lab = np.where(seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM, geom_entity[np.clip(seg[..., 0], 0, None)], -1)
        if camera in UPSIDE_DOWN:
            image, lab, depth = image[::-1, ::-1], lab[::-1, ::-1], depth[::-1, ::-1]
        rgb.append(np.ascontiguousarray(image))
        labels.append(np.ascontiguousarray(lab.astype(np.int8)))
        depths.append(np.where(depth < far, np.round(depth * 1000), 0).astype(np.uint16))  # millimetres, 0: none
        if trace["camera"] is None:
            trace["camera"] = _intrinsics(renderer.scene.camera[0], fovy, w, h, camera in UPSIDE_DOWN)

    try:
        obs, _ = env.reset()
        success, step, effort = False, 0, 0.0
        observe(0, 0.0, None)
        while step < steps:
            action = policy.get_action(obs)
            inserting = bool(spec.inserting and spec.inserting(policy._parse_obs(obs)))
            obs, _, _, _, info = env.step(action)
            step, effort = step + 1, float(action[3])
            observe(step, effort, None, inserting)
            puck_done = not spec.place_on_table or (np.linalg.norm(obs[4:6] - policy.goal[:2]) < 0.02
                                                    and obs[6] < policy.goal[2] + 0.005)
            if info["success"] and puck_done:
                success = True
                break
        if success:  # the scripted tail: open the gripper where it was closed, then move up and back
            start = obs[:3] + [0, -0.1, 0.15]
            holding = effort > 0 and tuple(sorted(("hand", spec.target))) in trace["contacts"][-1]
            tail = [("release", None)] * (RELEASE_STEPS if holding else 0) + [("retreat", start)] * RETREAT_STEPS
            for name, target in tail:
                move = np.zeros(3) if target is None else np.clip(10.0 * (target - obs[:3]), -1, 1)
                obs, *_ = env.step(np.append(move, -1.0))
                step += 1
                observe(step, -1.0, name)
    finally:
        if renderer is not None:
            renderer.close()
        env.close()
    return names, categories, rgb, labels, depths, trace, success, float(env.dt)


def _intrinsics(gl_camera, fovy: float, width: int, height: int, flipped: bool) -> dict[str, object]:
    """The pinhole camera of a rendered view: MuJoCo's vertical field of view, square pixels,
    centred; the world's up (z) in camera coordinates (x right, y down, z forward)."""
    forward, top = np.asarray(gl_camera.forward, float), np.asarray(gl_camera.up, float)
    right = np.cross(forward, top)
    up = np.array([right[2], -top[2], forward[2]])
    if flipped:  # the image was turned 180 degrees: x and y point the other way
        up[:2] *= -1
    f = height / 2 / np.tan(np.radians(fovy) / 2)
    return {"fx": float(f), "fy": float(f), "cx": (width - 1) / 2, "cy": (height - 1) / 2, "depth_scale": 1000.0,
            "up": (up / np.linalg.norm(up)).tolist()}


def _categories(spec: TaskSpec) -> list[str]:
    """The entities' categories, in the order of their names: the gripper is a ``gripper`` (the
    knowledge base's manipulator by prior; a library learned from these episodes is the gripper's).
    A labelling, not a simulation output: a cached episode is read with the categories given here."""
    return [GRIPPER, *(c for c, _ in spec.objects.values()), "table"]


def _episode(task: str, seed: int, camera: str, names, categories, rgb, labels, depth, meta) -> Episode:
    fps = meta["fps"]
    frames = [Frame(i, boxes_from_labels(lab, names, categories), i / fps) for i, lab in enumerate(labels)]
    h, w = labels[0].shape
    return Episode(task, seed, Recording(w, h, frames, fps, domain="tabletop"), list(rgb),
                   [{tuple(p) for p in c} for c in meta["contacts"]],
                   {n: np.asarray(p, float) for n, p in meta["positions"].items()}, meta["phases"],
                   meta["success"], dict(zip(names, categories)), camera,
                   [np.where(d > 0, d.astype(np.float32) / 1000, np.nan).astype(np.float32) for d in depth],
                   Camera(**meta["intrinsics"]))


def record_episode(task: str, seed: int, *, size: tuple[int, int] = (320, 240), steps: int | None = None,
                   camera: str = "front", cache: bool | str | Path = True) -> Episode:
    """One seeded, deterministic expert episode of ``task`` (a key of TASKS), from the cache where recorded."""
    if task not in TASKS:
        raise ValueError(f"unknown Meta-World task {task!r}; recorded tasks: {', '.join(TASKS)}")
    spec, steps = TASKS[task], MAX_STEPS if steps is None else steps
    directory = cache_dir() if cache is True else Path(cache) if cache else None
    key = f"{task}_s{seed}_{size[0]}x{size[1]}_{camera}_n{steps}_v{VERSION}"
    if directory is not None and (directory / f"{key}.json").is_file() and (directory / f"{key}.npz").is_file():
        meta = json.loads((directory / f"{key}.json").read_text())
        with np.load(directory / f"{key}.npz") as arrays:
            return _episode(task, seed, camera, meta["names"], _categories(spec), list(arrays["rgb"]),
                            list(arrays["labels"]), list(arrays["depth"]), meta)
    names, categories, rgb, labels, depth, trace, success, dt = _simulate(spec, seed, size, steps, camera)
    phases = expert_phases(spec, names, trace, dt)[::FRAME_STRIDE]
    picked = slice(None, None, FRAME_STRIDE)
    positions = np.array(trace["positions"])[picked]
    meta = {"task": task, "seed": seed, "env": spec.env, "camera": camera, "fps": 1.0 / (dt * FRAME_STRIDE),
            "names": names, "categories": categories, "success": success, "phases": phases,
            "contacts": [sorted(c) for c in trace["contacts"][picked]],
            "positions": {n: positions[:, k].tolist() for k, n in enumerate(names)}, "version": VERSION,
            "intrinsics": trace["camera"]}
    if directory is not None:
        directory.mkdir(parents=True, exist_ok=True)
        # a temporary name of this process's own: two processes recording one episode (evaluation
        # workers, a benchmark beside them) each rename a whole file into place, never one another's
        tmp = directory / f".{key}.{os.getpid()}.tmp.npz"
        np.savez_compressed(tmp, rgb=np.stack(rgb), labels=np.stack(labels), depth=np.stack(depth))
        tmp.replace(directory / f"{key}.npz")
        meta_tmp = directory / f".{key}.{os.getpid()}.tmp.json"
        meta_tmp.write_text(json.dumps(meta))
        meta_tmp.replace(directory / f"{key}.json")
    return _episode(task, seed, camera, names, categories, rgb, labels, depth, meta)
