% =============================================================================
% esec-lam knowledge base :: next and the look-ahead
% -----------------------------------------------------------------------------
% Part step(i) decides step i: i = 1 is `next` (the best feasible primitive in
% S_k, biased by the prior psi given `current`), i > 1 continue the rollout in
% the state that the post-conditions of the steps before i predict (set with
% confidence effect_conf; every other relation keeps its value: inertia).
%   score of step i = sigma_pre(state before i) + gamma * psi(u | u_i-1) + alpha * A_u
% Feasible: sigma_pre >= tau_feas and the primitive changes the state (one whose
% effects all hold already is no step).
% committed(i, P, Args) is the primitive step i settled on:
%   greedy (default): the reasoner solves after each step and adds it as a fact, so
%                     every state is known when its step is grounded;
%   joint:            all steps are grounded together and committed follows choose,
%                     so the best plan as a whole wins (for small problems).
% =============================================================================

mode(rollout).

% (The step parameter is i, not t: t is a contact value.)
#program step(i).

% ---- the state before step i ----------------------------------------------------------------
% changed(i, Ty, A, B, V, W): the latest value the steps before i set on (A, B)
reset(i, Ty, A, B) :- committed(i - 1, P, Args), effect_of(P, Args, Ty, A, B, _).
changed(i, Ty, A, B, V, effect_conf) :- committed(i - 1, P, Args), effect_of(P, Args, Ty, A, B, V).
changed(i, Ty, A, B, V, W) :- changed(i - 1, Ty, A, B, V, W), not reset(i, Ty, A, B).
touched(i, Ty, A, B) :- changed(i, Ty, A, B, _, _).

% ---- pre-conditions and effects in that state -----------------------------------------------
% sat(i, P, Args, Ty, A, B, V, W): pre-condition Ty(A, B) = V holds with confidence W
sat(i, P, Args, Ty, A, B, V, W) :- pre_of(P, Args, Ty, A, B, V), changed(i, Ty, A, B, V, W).
sat(i, P, Args, Ty, A, B, V, W) :- pre_of(P, Args, Ty, A, B, V), holds(0, Ty, A, B, V, W),
                                   not touched(i, Ty, A, B).
already(i, Ty, A, B, V) :- post_of(_, _, Ty, A, B, V), changed(i, Ty, A, B, V, _).
already(i, Ty, A, B, V) :- post_of(_, _, Ty, A, B, V), holds(0, Ty, A, B, V, _),
                           not touched(i, Ty, A, B).
effective(i, P, Args) :- post_of(P, Args, Ty, A, B, V), not already(i, Ty, A, B, V).

% ---- the choice -------------------------------------------------------------------------------
feasible(i, P, Args) :- effective(i, P, Args),
    #sum{ W * U, Ty, A, B : sat(i, P, Args, Ty, A, B, _, W), unit(P, pre, U) } >= tau_feas * sigma_unit.
{ choose(i, P, Args) : feasible(i, P, Args) } 1.
chose(i) :- choose(i, _, _).

% previous(i, P): the primitive before step i (idle where there was none)
previous(i, P) :- i = 1, current(P, _).
previous(i, idle) :- i = 1, not current(_, _).
previous(i, P) :- committed(i - 1, P, _).

% ---- what step i scores; greedy: each step below the one before, joint: all steps level -------
gain(i, sigma(Ty, A, B), W * U) :- choose(i, P, Args), sat(i, P, Args, Ty, A, B, _, W), unit(P, pre, U).
gain(i, prior, W * gamma / 1000 * sigma_unit) :- choose(i, P, _), previous(i, P0), prior(P0, P, W).
gain(i, affordance, Y) :- choose(i, P, Args), affordance_term(P, Args, Y), Y > 0.
% (below current's priorities 2 and 1; each level's ties go to the more specific primitive)
level(i, -2 * i + 2) :- mode(greedy).
level(i, 0) :- mode(joint).
:~ gain(i, Part, X), level(i, L). [-X@L, i, Part]
:~ choose(i, P, _), conditions(P, N), level(i, L). [-N@L-1, i, specificity]

% joint mode: the step's own choice is what it committed to
committed(i, P, Args) :- mode(joint), choose(i, P, Args).
committed(i, idle, ()) :- mode(joint), not chose(i).

% ---- the rollout's effects, as the post-conditions name them --------------------------------
effect(i, Ty, A, B, V) :- choose(i, P, Args), post_of(P, Args, Ty, A, B, V).
evidence(i, pre, Ty, A, B, V, W) :- choose(i, P, Args), sat(i, P, Args, Ty, A, B, V, W).
