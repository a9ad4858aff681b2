% =============================================================================
% esec-lam knowledge base :: functional roles
% -----------------------------------------------------------------------------
% role(O, R): object O plays role R in this decision, R in {manipulator, tool,
% recipient, support}. Roles come from category priors and, for every object,
% from its behaviour in the two observed states; an object whose category has
% no prior at all can still become a manipulator by behaviour.
% =============================================================================

% ---- category priors ---------------------------------------------------------------
role_category(C, manipulator) :- C = (hand; gripper; robot_hand; end_effector; effector).
role_category(C, support)     :- C = (table; counter; worktop; board; cutting_board; shelf;
                                      floor; tray; stand; mat; plate).
role_category(C, tool)        :- C = (knife; spoon; fork; spatula; ladle; whisk; screwdriver;
                                      hammer; scissors; peeler; tongs; saw).
role(O, R) :- category(O, C), role_category(C, R).

% ---- fixtures: the surfaces that stay put --------------------------------------------
% A table, a counter, a shelf is the context of a manipulation (what things rest on, what a
% hand leans on), not what a primitive acts on: a fixture fills no patient slot and becomes
% no tool by behaviour (below), and a manipulator touching it does not make it a focus of the
% look-ahead (candidates.lp). So a hand resting on the table engages what it acts on, not
% everything the table bears. It still fills the support (and recipient) slots its roles name.
fixture_category(C) :- C = (table; counter; worktop; top; shelf; floor; wall; hob).
fixture(O) :- category(O, C), fixture_category(C).

% ---- behaviour ------------------------------------------------------------------------
% support: something rests on it (on, in contact).
bears(S) :- holds(T, ssr, X, S, on, _), holds(T, contact, X, S, t, _).
role(S, support) :- bears(S).
% recipient: something is inside it, its category can receive, or (for a category
% without priors) a held object is brought above it while it is no support.
role(C, recipient) :- shows(ssr, _, C, inside).
role(C, recipient) :- affords(C, receiving, W), W >= 500.
held(O) :- role(M, manipulator), shows(contact, M, O, t), not role(O, manipulator).
supportive(S) :- bears(S).
supportive(S) :- category(S, C), role_category(C, support).
role(C, recipient) :- held(O), shows(ssr, O, C, above), not supportive(C), not known(C).
% tool: held by a manipulator while touching a third object it does not rest on.
role(X, tool) :- role(M, manipulator), holds(T, contact, M, X, t, _),
                 holds(T, contact, X, Y, t, _), Y != M, not role(Y, manipulator),
                 not holds(T, ssr, X, Y, on, _), not fixture(X).
% manipulator: in a scene without a manipulator by category, an object of a category
% without any prior that moves towards or away from something and touches nothing in
% either state (a free mover, as hands and grippers are before they grasp; a resting or
% carried object always touches something). Where a hand is known, a distance that changes
% is its doing: dsr is symmetric and cannot say which of the two moves.
known(O) :- category(O, C), role_category(C, _).
known(O) :- category(O, C), category_affords(C, _, _).
free_mover(O) :- shows(dsr, O, _, (getting_close; moving_apart)), object(O), not touches(O).
touches(O) :- shows(contact, O, _, t).
handed :- category(_, C), role_category(C, manipulator).
role(O, manipulator) :- free_mover(O), not known(O), not handed.

% ---- argument slots -----------------------------------------------------------------
% fills(O, R): O may stand in an argument slot of kind R; `patient` is any object
% that is not a manipulator; `target` a patient that is no surface by category (a hand
% approaches or leaves what it may manipulate, not the table under it).
fills(O, R) :- role(O, R).
fills(O, patient) :- object(O), not role(O, manipulator), not fixture(O).
fills(O, target) :- fills(O, patient), not surface(O).
surface(O) :- category(O, C), role_category(C, support).
% `context`: the one object of a scene that a learned primitive's context slot names (`kb learn`
% writes bind(P, 3, context) for a primitive it widened: its labels name two arguments). It is
% bound as kb learn bound it in every training example (kb/learn/examples.py, context_of): of the
% objects of a support category, the first fixture (the surface a manipulation happens on: a table,
% not a plate among the distractors), else the first of them, first in the order of the solver's
% constants. Not any object something rests on: a dense scene whose distractors rest on each other
% then adds no binding the model was never fitted on.
support_fixture(O) :- surface(O), fixture(O).
fixed_support :- support_fixture(_).
context(O) :- support_fixture(O), O = #min{ X : support_fixture(X) }.
context(O) :- surface(O), not fixed_support, O = #min{ X : surface(X) }.
% a scene with no object of a support category (categories without priors): the support by
% behaviour, the first object something rests on (bears/1), as the hand-written slots bind it
surfaced :- surface(_).
context(O) :- bears(O), not surfaced, O = #min{ X : bears(X) }.
fills(O, context) :- context(O).
% ablation (roles=off, interface.lp): roles no longer decide who fills a slot
fills(O, R) :- object(O), slot(_, _, R), roles = off.
