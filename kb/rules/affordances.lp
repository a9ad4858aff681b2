% =============================================================================
% esec-lam knowledge base :: affordances
% -----------------------------------------------------------------------------
% affords(O, F, W): object O affords F with prior strength W (permille). Priors
% come from the category; a caller's `affordances` on an object override them
% one by one. Affordances only bias the decision (the alpha term of decide.lp),
% they never exclude a primitive. Domains add categories in their own files.
% =============================================================================

% ---- derivation ----------------------------------------------------------------
% a category named by several files gets the strongest of their priors
category_affords(C, F, W) :- affords_category(C, F, _), W = #max{ X : affords_category(C, F, X) }.
overridden(O, F) :- affordance_given(O, F, _).
affords(O, F, W) :- affordance_given(O, F, W).
affords(O, F, W) :- category(O, C), category_affords(C, F, W), not overridden(O, F).

% ---- generic household categories (EPIC-100 names are in kitchen/) --------------
affords_category(C, graspable, 900) :- C = (cup; mug; glass; bowl; bottle; jar; can; jug;
                                            plate; pan; pot; lid; box; container; kettle;
                                            knife; spoon; fork; spatula; ladle; whisk;
                                            sponge; cloth; towel; cucumber; carrot; tomato;
                                            potato; onion; apple; banana; bread).
affords_category(C, receiving, 900) :- C = (cup; mug; glass; bowl; jar; jug; pan; pot; plate;
                                            box; container; sink; bin; basket; tray).
affords_category(C, pourable, 850)  :- C = (cup; mug; glass; bottle; jug; kettle; pan; pot; can).
affords_category(C, cuttable, 900)  :- C = (cucumber; carrot; tomato; potato; onion; apple;
                                            banana; bread; cheese; meat).
affords_category(C, openable, 900)  :- C = (door; drawer; cupboard; fridge; oven; microwave;
                                            dishwasher; lid; jar; bottle; box; container).

% ---- tabletop and robot categories ---------------------------------------------------
affords_category(C, graspable, 950) :- C = (block; cube; puck; peg; ball; handle; mug; tool).
affords_category(C, receiving, 900) :- C = (bin; box; tray; hole; slot; shelf; drawer).
affords_category(C, openable, 950)  :- C = (drawer; door; window; faucet).
