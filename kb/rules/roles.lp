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

% ---- behaviour ------------------------------------------------------------------------
% support: something rests on it (on, in contact).
role(S, support) :- holds(T, ssr, X, S, on, _), holds(T, contact, X, S, t, _).
% recipient: something is inside it, or its category can receive.
role(C, recipient) :- holds(_, ssr, _, C, inside, _).
role(C, recipient) :- affords(C, receiving, W), W >= 500.
% tool: held by a manipulator while touching a third object it does not rest on.
role(X, tool) :- role(M, manipulator), holds(T, contact, M, X, t, _),
                 holds(T, contact, X, Y, t, _), Y != M, not role(Y, manipulator),
                 not holds(T, ssr, X, Y, on, _).
% manipulator: an object of a category without any prior that moves towards or away
% from something while touching nothing (a free mover; hands and grippers do this).
known(O) :- category(O, C), role_category(C, _).
known(O) :- category(O, C), category_affords(C, _, _).
free_mover(O) :- holds(T, dsr, O, _, (getting_close; moving_apart), _),
                 object(O), not touches(T, O).
touches(T, O) :- holds(T, contact, O, _, t, _).
role(O, manipulator) :- free_mover(O), not known(O).

% ---- argument slots -----------------------------------------------------------------
% fills(O, R): O may stand in an argument slot of kind R; `patient` is any object
% that is not a manipulator.
fills(O, R) :- role(O, R).
fills(O, patient) :- object(O), not role(O, manipulator).
