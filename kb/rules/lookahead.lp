% =============================================================================
% esec-lam knowledge base :: next and the look-ahead
% -----------------------------------------------------------------------------
% Step i = 1 is `next`: the best feasible primitive in S_k, biased by the prior psi
% given `current`; steps i = 2..H continue the rollout in the state the
% post-conditions of the steps before i predict (set with confidence effect_conf;
% every other relation keeps its value: inertia).
%   score of step i = sigma_pre(state before i) + gamma * psi(u | u_i-1) + alpha * A_u
% (A library with a learned model of next ranks its steps by that model: below.)
% Feasible: sigma_pre >= tau(P) and the primitive changes the state (one whose
% effects all hold already is no step).
%   greedy (default): `next` is chosen by the weak constraints; every later step is the
%     argmax of its state (best/3, ranked as the weak constraints rank), so each step's
%     state follows from the steps before it;
%   joint: every step is chosen, all steps weigh the same, the best plan as a whole wins
%     (for small scenes: the grounding holds every reachable state).
% Part step(i, h) is step i, h = i - 1 its predecessor; part carry(h) hands step h's
% choice and state on (done/3, carried/6). The reasoner unrolls the parts for i = 1..H
% (kb/compile.py): each step's copy of a predicate defined here is named apart, so no step
% reads what it writes, gringo grounds each greedy step as plain facts, and the base
% program and all steps are one ground call. Hence the one convention of these parts:
% every atom of a predicate they define takes the step (i, or h for the step before) as
% its first argument; `kb check` enforces it. (The parameter is i, not t: t is a contact value.)
% `python -m clingo` grounds the base program only: it shows current, not these steps.
% =============================================================================

mode(rollout).

% the decided current is unsure where an instance of another primitive ranks within the next
% model's trust margin of it (next_gate(T), T permille of a decision score; decide.lp's rank is
% twice the score in units): step 1 then ranks by the state alone, without the weight after the
% current (a wrong current would bring the wrong one); a model trained with the current's
% indicators blanked too ranks both ways (kb/learn/following.py)
next_unsure :- next_gate(T), current(P, Args), score(0, P, Args, M), score(0, Q, _, M1), Q != P,
               M - M1 < 2 * T * sigma_unit.

#program step(i, h).

% ---- the state before step i ---------------------------------------------------------------
% changed(i, Ty, A, B, V, W): the latest value the steps before i set on (A, B)
reset(i, Ty, A, B) :- done(h, P, Args), effect_of(P, Args, Ty, A, B, _).
changed(i, Ty, A, B, V, effect_conf) :- done(h, P, Args), effect_of(P, Args, Ty, A, B, V).
changed(i, Ty, A, B, V, W) :- carried(h, Ty, A, B, V, W), not reset(i, Ty, A, B).
touched(i, Ty, A, B) :- changed(i, Ty, A, B, _, _).

% ---- pre-conditions and effects in that state ----------------------------------------------
% sat(i, P, Args, Ty, A, B, V, W): pre-condition Ty(A, B) = V holds with confidence W
sat(i, P, Args, Ty, A, B, V, W) :- pre_of(P, Args, Ty, A, B, V), changed(i, Ty, A, B, V, W).
sat(i, P, Args, Ty, A, B, V, W) :- pre_of(P, Args, Ty, A, B, V), holds(0, Ty, A, B, V, W),
                                   not touched(i, Ty, A, B).
already(i, Ty, A, B, V) :- post_of(_, _, Ty, A, B, V), changed(i, Ty, A, B, V, _).
already(i, Ty, A, B, V) :- post_of(_, _, Ty, A, B, V), holds(0, Ty, A, B, V, _),
                           not touched(i, Ty, A, B).
effective(i, P, Args) :- post_of(P, Args, Ty, A, B, V), not already(i, Ty, A, B, V).
feasible(i, P, Args) :- effective(i, P, Args), tau(P, T), not next_model,
    #sum{ W * U, Ty, A, B, V : sat(i, P, Args, Ty, A, B, V, W), pair_of(Args, I, J, A, B),
                               unit(P, pre, Ty, I, J, V, U) } >= T * sigma_unit.

% previous(i, P): the primitive before step i (idle where there was none)
previous(i, P) :- done(h, P, _).
previous(i, idle) :- not acted(h).

% ---- a learned model of next (library.lp: next_model) --------------------------------------------
% Where the library has one, a step is one of its learned primitives other than the one before,
% ranked by that model alone: its state weights over the state before the step, its weight after
% the previous primitive and its weight for the category of the object it is done to (its slot 2),
% less its bias (permille; kb/learn/following.py). The pre-conditions'
% sigma describes the transition into a phase, not which phase follows.
standing(i, Ty, A, B, V, W) :- changed(i, Ty, A, B, V, W).
standing(i, Ty, A, B, V, W) :- holds(0, Ty, A, B, V, W), not touched(i, Ty, A, B).
% step 1 also reads how S_k was reached: the state S_k-1 before it (S_k itself at k = 0, as
% state.lp's before/1) and each relation's transition, worth the product of its two confidences
% (as decide.lp's turned/8); a later step has no observed transition and reads neither
earlier(i, Ty, A, B, V, W) :- i = 1, next_history, before(S), holds(S, Ty, A, B, V, W).
went(i, Ty, A, B, V0, V1, W0 * W1 / 1000) :- earlier(i, Ty, A, B, V0, W0), holds(0, Ty, A, B, V1, W1).
feasible(i, P, Args) :- next_model, instance(P, Args), next_offset(P, _), not previous(i, P).
follows(i, P, Args, X - B) :- feasible(i, P, Args), next_model, next_offset(P, B),
    X = #sum{ W * C / 1000, Ty, A, B2, V : next_weight(P, Ty, I, J, V, W), pair_of(Args, I, J, A, B2),
                                          standing(i, Ty, A, B2, V, C);
              W * C / 1000, before, Ty, A, B2, V : next_before_weight(P, Ty, I, J, V, W), pair_of(Args, I, J, A, B2),
                                                   earlier(i, Ty, A, B2, V, C);
              W * C / 1000, change, Ty, A, B2, V0, V1 : next_change_weight(P, Ty, I, J, V0, V1, W),
                                                        pair_of(Args, I, J, A, B2), went(i, Ty, A, B2, V0, V1, C);
              W, after : previous(i, P0), next_follow(P0, P, W), trusted(i);
              W, object : next_object(P, C, W), pos(Args, 2, O), category(O, C) }.
trusted(i) :- i > 1.
trusted(i) :- i = 1, not next_unsure.
chosen(i) :- choose(i, _, _).
:- next_model, weighs(i), feasible(i, _, _), not chosen(i).

% ---- the choice --------------------------------------------------------------------------------
weighs(i) :- i = 1.
weighs(i) :- mode(joint).
{ choose(i, P, Args) : feasible(i, P, Args) } 1 :- weighs(i).
choose(i, P, Args) :- best(i, P, Args), i > 1, mode(greedy).
score(i, P, Args, X) :- follows(i, P, Args, X), mode(greedy).
score(i, P, Args, X) :- feasible(i, P, Args), mode(greedy), not next_model,
    X = #sum{ W * U, sigma, Ty, A, B, V : sat(i, P, Args, Ty, A, B, V, W), pair_of(Args, I, J, A, B),
                                          unit(P, pre, Ty, I, J, V, U);
              W * gamma / 1000 * sigma_unit, prior : previous(i, P0), psi(P0, P, W);
              Y, affordance : affordance_term(P, Args, Y) }.

% the ranked candidates of next (step 1, greedy): next_ranked(i, P, Args, X, N), X what the
% instance scores in units (as gain/3 adds it up: a learned next model's permille times
% sigma_unit), N its conditions, the tie-break of the weak constraints; the reasoner reports them
% in that order as `next_alternatives` (joint mode ranks plans, not step 1 alone: none there)
next_ranked(i, P, Args, X * sigma_unit, N) :- score(i, P, Args, X), next_model, conditions(P, N), i = 1.
next_ranked(i, P, Args, X, N) :- score(i, P, Args, X), not next_model, conditions(P, N), i = 1.

% the argmax of step i, ranked as the weak constraints rank (the same two rules as for
% current in decide.lp: base rules are not grounded again for a part's new atoms)
top(i, R) :- score(i, _, _, _), R = #max{ (X, N) : score(i, P, Args, X), conditions(P, N) }.
best(i, P, Args) :- top(i, (X, N)), (P, Args) = B,
                    B = #min{ (Q, A) : score(i, Q, A, X), conditions(Q, N) }.

% did(i, P, Args): the primitive step i settled on
did(i, P, Args) :- best(i, P, Args), mode(greedy).
did(i, P, Args) :- choose(i, P, Args), mode(joint).

% ---- what a step scores; the weak constraints (below current's, 12..10) -------------------------
% (in units, as every gain: the learned score is permille)
gain(i, next, X * sigma_unit) :- choose(i, P, Args), follows(i, P, Args, X).
gain(i, sigma(Ty, A, B), W * U) :- choose(i, P, Args), not next_model, sat(i, P, Args, Ty, A, B, V, W),
                                   pair_of(Args, I, J, A, B), unit(P, pre, Ty, I, J, V, U).
gain(i, prior, W * gamma / 1000 * sigma_unit) :- choose(i, P, _), previous(i, P0), psi(P0, P, W), not next_model.
gain(i, affordance, Y) :- choose(i, P, Args), affordance_term(P, Args, Y), Y > 0, not next_model.
:~ gain(i, Part, X), weighs(i). [-X@6, i, Part]
:~ choose(i, P, _), conditions(P, N), weighs(i). [-N@5, i, specificity]
:~ choose(i, P, Args), weighs(i), mode(greedy), not best(i, P, Args). [1@4, i, order]

% ---- the rollout's effects, as the post-conditions name them -------------------------------------
effect(i, Ty, A, B, V) :- choose(i, P, Args), post_of(P, Args, Ty, A, B, V).
evidence(i, pre, Ty, A, B, V, W) :- choose(i, P, Args), sat(i, P, Args, Ty, A, B, V, W).

#program carry(i).
% what step i (0: current) hands on to step i + 1
done(i, P, Args) :- did(i, P, Args).
acted(i) :- did(i, _, _).
carried(i, Ty, A, B, V, W) :- changed(i, Ty, A, B, V, W).
