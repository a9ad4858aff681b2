% =============================================================================
% esec-lam knowledge base :: the core primitive library (CONTRACT section 1)
% -----------------------------------------------------------------------------
% One block per primitive:
%   signature(P, R1, R2[, R3])   argument slots, manipulator first; a slot is a role
%                                (manipulator, tool, recipient, support), `patient`
%                                (any object that is not a manipulator) or `target`
%                                (a patient that is no surface: roles.lp)
%   pre(P, Ty, I, J, V)          before P: Ty(arg I, arg J) = V
%   post(P, Ty, I, J, V)         what P establishes (effects only: relations P leaves
%                                unchanged carry over by inertia and are not repeated)
%   cue(P, I, F)                 affordance F of arg I makes P more plausible (soft)
% Conventions that keep grounding small (kb check refuses only a chain of fewer than two pairs):
%   * a three-argument primitive relates its arguments as a chain (1,2), (2,3);
%   * a condition on a pair whose slots are not both roles should be informative:
%     contact n, ssr none and dsr stable hold between most pairs of a scene.
% Relation vocabulary: contact t|n, ssr inside|on|above|below|around|none,
% dsr getting_close|moving_apart|stable|halting_together|moving_together|
% fixed_moving_together. Orientation is not in the vocabulary, so tilt and pour
% are defined by where the held object is relative to the recipient, and open and
% close by the hand moving away from / towards the (fixed) box of what it opens.
% =============================================================================

% ---- approach(M, O): the manipulator moves towards an object it does not touch ----
signature(approach, manipulator, target).
pre(approach,  contact, 1, 2, n).
post(approach, dsr,     1, 2, getting_close).
cue(approach, 2, graspable).

% ---- grasp(M, O): the manipulator closes on the object it was approaching -----------
signature(grasp, manipulator, patient).
pre(grasp,  contact, 1, 2, n).
pre(grasp,  dsr,     1, 2, getting_close).
post(grasp, contact, 1, 2, t).
post(grasp, dsr,     1, 2, halting_together).
cue(grasp, 2, graspable).

% ---- lift(M, O, S): the held object leaves the support it rested on -----------------
signature(lift, manipulator, patient, support).
pre(lift,  contact, 1, 2, t).
pre(lift,  contact, 2, 3, t).
pre(lift,  ssr,     2, 3, on).
post(lift, contact, 2, 3, n).
post(lift, ssr,     2, 3, above).
post(lift, dsr,     2, 3, moving_apart).
cue(lift, 2, graspable).

% ---- move(M, O): the manipulator sets the held object in motion ---------------------
signature(move, manipulator, patient).
pre(move,  contact, 1, 2, t).
pre(move,  dsr,     1, 2, halting_together).
post(move, dsr,     1, 2, moving_together).
cue(move, 2, graspable).

% ---- place(M, O, S): the held object comes to rest on a support ---------------------
signature(place, manipulator, patient, support).
pre(place,  contact, 1, 2, t).
pre(place,  contact, 2, 3, n).
pre(place,  ssr,     2, 3, above).
pre(place,  dsr,     2, 3, getting_close).
post(place, contact, 2, 3, t).
post(place, ssr,     2, 3, on).
post(place, dsr,     2, 3, halting_together).
cue(place, 2, graspable).

% ---- release(M, O): the manipulator lets go of an object that is at rest ------------
signature(release, manipulator, patient).
pre(release,  contact, 1, 2, t).
pre(release,  dsr,     1, 2, halting_together).
post(release, contact, 1, 2, n).

% ---- retreat(M, O): the manipulator moves away from an object it does not touch -----
signature(retreat, manipulator, target).
pre(retreat,  contact, 1, 2, n).
post(retreat, dsr,     1, 2, moving_apart).

% ---- push(M, O, S): the touched object slides along its support ---------------------
signature(push, manipulator, patient, support).
pre(push,  contact, 1, 2, t).
pre(push,  contact, 2, 3, t).
pre(push,  dsr,     2, 3, halting_together).
post(push, dsr,     2, 3, fixed_moving_together).
cue(push, 2, graspable).

% ---- tilt(M, O, C): the held object is brought to rest above a recipient ------------
signature(tilt, manipulator, patient, recipient).
pre(tilt,  contact, 1, 2, t).
pre(tilt,  ssr,     2, 3, above).
pre(tilt,  dsr,     2, 3, getting_close).
post(tilt, dsr,     2, 3, stable).
cue(tilt, 2, pourable).
cue(tilt, 3, receiving).

% ---- pour(M, O, C): the object held above a recipient is emptied and withdrawn
signature(pour, manipulator, patient, recipient).
pre(pour,  contact, 1, 2, t).
pre(pour,  ssr,     2, 3, above).
post(pour, dsr,     2, 3, moving_apart).
cue(pour, 2, pourable).
cue(pour, 3, receiving).

% ---- cut(M, T, O): a held tool comes into sliding contact with an object -------------
signature(cut, manipulator, tool, patient).
pre(cut,  contact, 1, 2, t).
pre(cut,  dsr,     2, 3, getting_close).
post(cut, contact, 2, 3, t).
post(cut, dsr,     2, 3, fixed_moving_together).
cue(cut, 3, cuttable).

% ---- insert(M, O, C): the held object goes into a recipient -------------------------
signature(insert, manipulator, patient, recipient).
pre(insert,  contact, 1, 2, t).
pre(insert,  ssr,     2, 3, above).
pre(insert,  dsr,     2, 3, getting_close).
post(insert, contact, 2, 3, t).
post(insert, ssr,     2, 3, inside).
cue(insert, 3, receiving).

% ---- remove(M, O, C): the held object is taken out of a recipient -------------------
signature(remove, manipulator, patient, recipient).
pre(remove,  contact, 1, 2, t).
pre(remove,  ssr,     2, 3, inside).
post(remove, contact, 2, 3, n).
post(remove, ssr,     2, 3, above).
post(remove, dsr,     2, 3, moving_apart).
cue(remove, 3, receiving).

% ---- open(M, O) / close(M, O): pulling away from / pushing towards what is opened ---
signature(open, manipulator, patient).
pre(open,  contact, 1, 2, t).
pre(open,  dsr,     1, 2, halting_together).
post(open, dsr,     1, 2, moving_apart).
cue(open, 2, openable).

signature(close, manipulator, patient).
pre(close,  contact, 1, 2, t).
pre(close,  dsr,     1, 2, halting_together).
post(close, dsr,     1, 2, getting_close).
cue(close, 2, openable).

% ---- stir(M, T, C): a held tool inside a recipient starts moving in it --------------
signature(stir, manipulator, tool, recipient).
pre(stir,  contact, 1, 2, t).
pre(stir,  ssr,     2, 3, inside).
pre(stir,  dsr,     2, 3, halting_together).
post(stir, dsr,     2, 3, fixed_moving_together).
cue(stir, 3, receiving).

% ---- how they are said --------------------------------------------------------------
%   template(P, "text")   how the explanation says P (paper, section 3.6): {a1} {a2} {a3}
%                         the caller's object ids of the arguments, {r1} {r2} {r3} the roles
%                         their slots name; the salient relations, their events and
%                         confidences are appended; `default` is for primitives without a
%                         template of their own. No rule reads these facts. They close the
%                         file (a domain's too), so that a template added or reworded moves
%                         no rule that an explanation cites by its line.
template(default,  "{r1} {a1} performs the primitive on {a2}").
template(approach, "the {r1} {a1} approaches {a2}").
template(grasp,    "the {r1} {a1} grasps {a2}").
template(lift,     "the {r1} {a1} lifts {a2} off {a3}").
template(move,     "the {r1} {a1} moves {a2} while holding it").
template(place,    "the {r1} {a1} places {a2} on {a3}").
template(release,  "the {r1} {a1} releases {a2}").
template(retreat,  "the {r1} {a1} withdraws from {a2}").
template(push,     "the {r1} {a1} pushes {a2} along {a3}").
template(tilt,     "the {r1} {a1} tilts {a2} over {a3}").
template(pour,     "the {r1} {a1} pours from {a2} into {a3}").
template(cut,      "the {r1} {a1} cuts {a3} with {a2}").
template(insert,   "the {r1} {a1} puts {a2} into {a3}").
template(remove,   "the {r1} {a1} takes {a2} out of {a3}").
template(open,     "the {r1} {a1} opens {a2}").
template(close,    "the {r1} {a1} closes {a2}").
template(stir,     "the {r1} {a1} stirs {a3} with {a2}").
