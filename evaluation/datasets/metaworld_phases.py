"""The expert's primitive at every control step of a Meta-World episode, read from the simulator state.

    phases = expert_phases(spec, names, trace, dt)    # evaluation.datasets.metaworld records them

The labelling behind every episode's ``phases`` (evaluation.datasets.metaworld), apart from the
simulation: the thresholds below are physical (metres, metres per second, control steps) and name
when one phase gives way to the next.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from evaluation.datasets.metaworld import TaskSpec

V_REST = 0.03        # m/s: an object slower than this rests
V_PART = 0.1         # m/s: a part on a joint faster than this is being operated (slower: settling)
LIFT_OFF = 0.003     # m above its resting height: a held object has left its support
LIFT_HEIGHT = 0.04   # m above lift-off: lifting becomes moving
LIFT_SHIFT = 0.02    # m sideways from lift-off: lifting becomes moving
GRASP_DIST = 0.03    # m from the hand's centre: a closing gripper is grasping the object
PLACE_HEIGHT = 0.04  # m above its resting height: a held object coming down is being placed
HELD = ("grasp", "lift", "move", "place", "insert")
MIN_RUN = 3          # control steps: shorter phase runs merge into the run before


def _runs_merged(labels: list[str], min_run: int) -> list[str]:
    """Runs shorter than ``min_run`` take the label of the run before them (the first run is kept)."""
    out = list(labels)
    i = 0
    while i < len(out):
        j = i
        while j < len(out) and out[j] == out[i]:
            j += 1
        if i > 0 and j - i < min_run:
            out[i:j] = [out[i - 1]] * (j - i)
        i = j
    return out


def expert_phases(spec: TaskSpec, names: list[str], trace: dict, dt: float) -> list[str]:
    """The expert's primitive at every control step, read from the simulator state.

    free:  approach until the hand touches the object; grasp (the gripper closing within
           GRASP_DIST of the object, or touching it, while it rests); push (touching, the object
           sliding on the table); lift (held LIFT_OFF or more above its resting height, less than
           LIFT_HEIGHT above and LIFT_SHIFT aside from where it left it); move (held off the
           table); place (held, coming down, within PLACE_HEIGHT of its resting height); insert (held and
           touching the recipient, or in the policy's insert stroke); release (the policy opens
           the gripper on it). articulated: approach until the part moves with the hand
           touching it (10 steps before to 5 after: contacts with a pushed handle flicker), then
           the task's action (open, close, press). reach: approach. All: release and retreat
           in the scripted tail; short runs merge into the run before.
    """
    k = names.index(spec.target)
    pos, hand = np.array(trace["positions"])[:, k], np.array(trace["positions"])[:, 0]
    speed = np.r_[0.0, np.linalg.norm(np.diff(pos, axis=0), axis=1) / dt]
    vz = np.r_[0.0, np.diff(pos[:, 2]) / dt]
    rest_z = pos[0, 2]
    pair = tuple(sorted(("hand", spec.target)))
    touched = np.array([pair in c for c in trace["contacts"]])
    out, state, liftoff = [], "approach", None
    for t, contacts in enumerate(trace["contacts"]):
        touch = touched[t]
        on_table = tuple(sorted(("table", spec.target))) in contacts
        moving = speed[t] > V_REST
        if trace["tail"][t]:
            state = trace["tail"][t]
        elif spec.kind == "free" and state == "approach" and trace["effort"][t] > 0 and not moving \
                and np.linalg.norm(hand[t] - pos[t]) < GRASP_DIST:
            state = "grasp"  # the gripper closes on the object before the pads touch it
        elif spec.kind == "articulated":  # contacts with a pushed handle flicker: any touch close in time
            operated = speed[t] > V_PART and touched[max(0, t - 10):t + 6].any()
            state = spec.action if operated or state == spec.action else state
        elif spec.kind == "free" and state in HELD and trace["effort"][t] <= 0:
            state = "release"  # the policy opens the gripper itself
        elif spec.kind == "free" and touch:
            if (spec.recipient and tuple(sorted((spec.recipient, spec.target))) in contacts) or trace["insert"][t] \
                    or state == "insert":
                state = "insert"
            elif pos[t, 2] - rest_z < LIFT_OFF and (state == "grasp" or (trace["effort"][t] > 0 and not moving)):
                state = "grasp"  # closing fingers may roll or shift the object: still grasping
            elif pos[t, 2] - rest_z < LIFT_OFF and on_table:
                state = "push" if moving else state
            else:
                liftoff = pos[t] if liftoff is None else liftoff
                if state in ("approach", "grasp", "push", "lift") and pos[t, 2] - liftoff[2] < LIFT_HEIGHT \
                        and np.linalg.norm(pos[t, :2] - liftoff[:2]) < LIFT_SHIFT:
                    state = "lift"
                elif (vz[t] < -V_REST and pos[t, 2] - rest_z < PLACE_HEIGHT) or state == "place":
                    state = "place"
                else:
                    state = "move"
        if state == "approach":
            rest_z = pos[t, 2]  # objects settle after the reset: their height when the hand gets there
        out.append(state)
    return _runs_merged(out, MIN_RUN)
