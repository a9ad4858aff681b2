% =============================================================================
% esec-lam knowledge base :: kitchen :: affordance and role priors of the
% 300 EPIC-100 noun classes (nouns.lp lists them with their EPIC group)
% -----------------------------------------------------------------------------
% Group defaults first, then per-noun exceptions. Weights are permille priors
% (soft cues for decide.lp), not certainties: edit them here.
% =============================================================================

% ---- group defaults ----------------------------------------------------------------
graspable_group(G) :- G = (cutlery; crockery; cookware; containers; utensils; vegetables;
                           fruits_and_nuts; baked_goods_and_grains; meat_and_substitute;
                           dairy_and_eggs; drinks; spices_and_herbs_and_sauces; prepared_food;
                           cleaning_equipment_and_material; materials; rubbish).
affords_category(C, graspable, 850) :- epic_noun(C, G), graspable_group(G).
affords_category(C, cuttable, 800)  :- epic_noun(C, G),
    G = (vegetables; fruits_and_nuts; baked_goods_and_grains; meat_and_substitute; prepared_food).
affords_category(C, receiving, 850) :- epic_noun(C, G), G = (crockery; cookware; containers).
affords_category(C, pourable, 700)  :- epic_noun(C, G), G = (crockery; cookware; containers; drinks).
affords_category(C, openable, 800)  :- epic_noun(C, storage).
role_category(C, tool)    :- epic_noun(C, cutlery).
role_category(C, manipulator) :- epic_noun(C, hand).

% ---- exceptions ------------------------------------------------------------------------
% appliances and furniture that open, receive or support
affords_category(C, openable, 900)  :- C = (fridge; oven; dishwasher; microwave; freezer;
                                            machine_washing; door_kitchen; drawer; window; lid;
                                            jar; bottle; bag; box; package; can; container; cap).
affords_category(C, receiving, 900) :- C = (sink; drawer; cupboard; fridge; freezer; oven;
                                            microwave; dishwasher; bin; kettle; blender;
                                            processor_food; colander; rack_drying; basket).
affords_category(C, graspable, 900) :- C = (kettle; blender; toaster; scale; phone; plug;
                                            knob; wire; control_remote; battery; lighter; key; pen;
                                            book; recipe; bar; balloon).
affords_category(C, pourable, 900)  :- C = (kettle; bottle; jug; teapot; liquid; liquid_washing;
                                            milk; oil; sauce; water; juice; flour; sugar; salt;
                                            rice; pasta; cereal).
role_category(C, tool) :- C = (spatula; scissors; peeler_potato; grater; ladle; tongs;
                               pin_rolling; whisk; slicer; cutter_pizza; masher; pestle;
                               opener_bottle; chopstick; sponge; brush; cloth).
role_category(C, support) :- C = (board_chopping; top; floor; shelf; stand; tray; mat;
                                  mat_sushi; rack_drying; plate; hob; table).
affords_category(C, receiving, 500) :- C = (board_chopping; top; hob).
% controls that are pressed or turned (EPIC's turn-on / turn-off / press)
affords_category(C, pressable, 850) :- C = (tap; button; knob; switch; alarm; light; fan_extractor;
                                            tv; heater; power; computer; camera; maker_coffee;
                                            cooker_slow; machine_sous_vide; hoover; watch; cd; plug).
affords_category(C, graspable, 700) :- C = (ice; candle; hoover; watch; camera; cd).
role_category(C, support) :- C = (chair; ladder; airer; kitchen).
% no manipulation affordance: named so that the table visibly covers every class
inert(C) :- C = (heat; rest; air; face; wall).
