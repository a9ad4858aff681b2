% =============================================================================
% esec-lam knowledge base :: verbal explanation templates (paper, section 3.6)
% -----------------------------------------------------------------------------
%   template(P, "text")   how primitive P is said; `default` is for primitives
%                         without a template of their own
% Placeholders: {a1} {a2} {a3} the caller's object ids of the arguments, {r1} {r2} {r3}
% the roles their slots name (signature/3,4). The explanation appends the salient
% relations, their events and confidences; no rule reads these facts.
% =============================================================================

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
