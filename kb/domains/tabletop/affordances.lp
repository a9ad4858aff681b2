% =============================================================================
% esec-lam knowledge base :: tabletop :: robot and table-top categories
% -----------------------------------------------------------------------------
% Adds the affordance `pressable` (buttons) to the vocabulary of CONTRACT 1.
% =============================================================================
affords_category(C, graspable, 950) :- C = (puck; block; cube; peg; ball; mug; hammer; nut;
                                            lever; handle; dial; stick; plate; faucet_handle).
affords_category(C, openable, 950)  :- C = (drawer; door; window; box; faucet).
affords_category(C, receiving, 900) :- C = (bin; box; shelf; hole; slot; drawer; basket; goal;
                                            cup; mug).
affords_category(C, pressable, 950) :- C = (button; button_box; switch; lever; dial).
role_category(C, manipulator) :- C = (gripper; robot; end_effector; robot_hand).
role_category(C, support) :- C = (table; shelf; wall).
