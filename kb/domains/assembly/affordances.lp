% =============================================================================
% esec-lam knowledge base :: assembly :: categories of Assembly101 toy parts
% -----------------------------------------------------------------------------
% Toy vehicles are built from parts that are all graspable; screws go into parts;
% the screwdriver and the wrench are tools; the mat carries everything.
% =============================================================================
part(C) :- C = (chassis; cabin; interior; wheel; boom; arm; bucket; roof; body; base; blade;
                track; seat; window; light; ladder; mixer; dumper; crane; hook; axle; bolt;
                nut; screw; bumper; engine; grill; rear; front; turntable; basket; battery_cover).
affords_category(C, graspable, 950) :- part(C).
affords_category(C, receiving, 600) :- part(C), C != screw.
affords_category(C, graspable, 950) :- C = (screwdriver; wrench; finished_toy).
role_category(C, tool) :- C = (screwdriver; wrench; nut_driver).
role_category(C, support) :- C = (mat; table; base).
