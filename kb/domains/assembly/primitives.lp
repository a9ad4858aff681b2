% =============================================================================
% esec-lam knowledge base :: assembly :: primitives of toy assembly (Assembly101)
% -----------------------------------------------------------------------------
% position(M, O, X): the held part is brought onto another part and stops there;
% screw / unscrew(M, O, X): the part sits on / in the other and turns relative to it.
% The screw goes from resting on the part into it and back out (ssr on <-> inside).
% =============================================================================

signature(position, manipulator, patient, patient).
pre(position,  contact, 1, 2, t).
pre(position,  dsr,     2, 3, getting_close).
post(position, contact, 2, 3, t).
post(position, dsr,     2, 3, halting_together).

signature(screw, manipulator, patient, patient).
pre(screw,  contact, 1, 2, t).
pre(screw,  contact, 2, 3, t).
pre(screw,  ssr,     2, 3, on).
post(screw, ssr,     2, 3, inside).
post(screw, dsr,     2, 3, fixed_moving_together).

signature(unscrew, manipulator, patient, patient).
pre(unscrew,  contact, 1, 2, t).
pre(unscrew,  contact, 2, 3, t).
pre(unscrew,  ssr,     2, 3, inside).
post(unscrew, ssr,     2, 3, on).
post(unscrew, dsr,     2, 3, fixed_moving_together).

% ---- how they are said (the format: the end of kb/rules/primitives.lp) ----
template(position, "the {r1} {a1} positions {a2} on {a3}").
template(screw,    "the {r1} {a1} screws {a2} into {a3}").
template(unscrew,  "the {r1} {a1} unscrews {a2} from {a3}").
