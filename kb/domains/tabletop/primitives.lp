% =============================================================================
% esec-lam knowledge base :: tabletop :: robot gripper scenes (Meta-World style)
% -----------------------------------------------------------------------------
% press(M, O): the gripper comes into contact with a button and pushes it in,
% which a 2D view sees as contact with no motion of the button's box.
% =============================================================================

signature(press, manipulator, patient).
pre(press,  contact, 1, 2, n).
pre(press,  dsr,     1, 2, getting_close).
post(press, contact, 1, 2, t).
post(press, dsr,     1, 2, fixed_moving_together).
cue(press, 2, pressable).

% ---- how it is said (the format: the end of kb/rules/primitives.lp) ----
template(press, "the {r1} {a1} presses {a2}").
