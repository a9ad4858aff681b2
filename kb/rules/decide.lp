% =============================================================================
% esec-lam knowledge base :: the decision of `current`
% -----------------------------------------------------------------------------
% The paper's confidence-aware satisfaction, as integers (products are ordered so
% that no intermediate term leaves clingo's 32-bit range). A satisfied condition of
% a set of N conditions is worth W * sigma_unit / N, W its confidence in permille as scored
% (holds/6, state.lp: relative to the state's most confident relation by default, as observed
% with -c scoring=paper), so a fully satisfied set with confidence 1 is worth sigma_unit*1000 (sigma = 1):
%   sigma_u(S) = mean over Pre(u) of 1[r = r*] * p      (paper, section 3.5; p / p_max by default)
% An absent relation is UNK with confidence 0: it still counts in N, so missing
% evidence lowers sigma and never makes a primitive feasible.
%   current at k: sigma = (sigma_pre(S_k-1) + sigma_post(S_k)) / 2, plus alpha * A_u
% (priority 12; exact ties go to the more specific primitive, 11, then term order, 10)
% with A_u the mean of the affordance priors its cues name (a soft bias). At the
% first event S_k stands in for S_k-1 (state.lp). Only instances with
% sigma >= tau(P) (tau_feas unless the library gives P a threshold) are feasible; `idle` is what remains when none is.
% `next` and the rollout are decided by the step parts of lookahead.lp.
% =============================================================================

% ---- units ----------------------------------------------------------------------------
% unit(P, Ph, Ty, I, J, V, U): what a satisfied condition is worth per permille of confidence,
% its share of the phase's weight (library.lp): sigma_unit / N where all weigh the same
unit(P, Ph, Ty, I, J, V, sigma_unit * W / N) :- weight(P, Ph, Ty, I, J, V, W), not learned(P),
    N = #sum{ X, Ty2, I2, J2, V2 : weight(P, Ph, Ty2, I2, J2, V2, X) }, N > 0.
% a learned primitive's weights are its linear model's (library.lp): sigma_unit per 1000 of weight
unit(P, Ph, Ty, I, J, V, sigma_unit * W / 1000) :- weight(P, Ph, Ty, I, J, V, W), learned(P).
unit(P, Ph, Ty, I, J, V, -sigma_unit * W / 1000) :- against(P, Ph, Ty, I, J, V, W).
change_unit(P, Ty, I, J, V0, V1, sigma_unit * W / 1000) :- change_weight(P, Ty, I, J, V0, V1, W), W > 0.
change_unit(P, Ty, I, J, V0, V1, -sigma_unit * -W / 1000) :- change_weight(P, Ty, I, J, V0, V1, W), W < 0.
history_unit(P, Ty, I, J, V, sigma_unit * W / 1000) :- history_weight(P, Ty, I, J, V, W), W > 0.
history_unit(P, Ty, I, J, V, -sigma_unit * -W / 1000) :- history_weight(P, Ty, I, J, V, W), W < 0.
afford_unit(P, I, F, sigma_unit * W / 1000) :- afford_weight(P, I, F, W), W > 0.
afford_unit(P, I, F, -sigma_unit * -W / 1000) :- afford_weight(P, I, F, W), W < 0.
% (a learned primitive's model is its score: the cues of a hand-written definition it replaced
% do not bias it)
cue_of(P, I, F) :- cue(P, I, F), not learned(P).
cues(P, N) :- primitive(P), N = #count{ I, F : cue_of(P, I, F) }, N > 0.
% specificity: how many relations a primitive speaks about; breaks exact ties only,
% in favour of the instance that accounts for more of the scene (push over move)
conditions(P, N) :- primitive(P), N = #count{ Ph, Ty, I, J, V : cond(P, Ph, Ty, I, J, V) }.

% ---- the affordance term alpha * A_u ---------------------------------------------------
affordance_term(P, Args, Y) :- instance(P, Args),
    Y = #sum{ alpha * W / 1000 * sigma_unit / N, I, F :
              cue_of(P, I, F), pos(Args, I, O), affords(O, F, W), cues(P, N) }.

% ---- current: the transition from S_k-1 to S_k -----------------------------------------
% transition(P, Args, Ph, Ty, A, B, V, W): condition Ty(A, B) = V of phase Ph holds (conf. W)
transition(P, Args, pre, Ty, A, B, V, W)  :- pre_of(P, Args, Ty, A, B, V), before(S),
                                             holds(S, Ty, A, B, V, W).
transition(P, Args, post, Ty, A, B, V, W) :- post_of(P, Args, Ty, A, B, V), holds(0, Ty, A, B, V, W).
% contrary(P, Args, Ph, Ty, A, B, V, W): a relation that argues against P holds (conf. W)
contrary(P, Args, pre, Ty, A, B, V, W) :- instance(P, Args), against(P, pre, Ty, I, J, V, _),
                                          pair_of(Args, I, J, A, B), before(S), holds(S, Ty, A, B, V, W).
contrary(P, Args, post, Ty, A, B, V, W) :- instance(P, Args), against(P, post, Ty, I, J, V, _),
                                           pair_of(Args, I, J, A, B), holds(0, Ty, A, B, V, W).
% turned(P, Args, Ty, A, B, V0, V1, W): a learned change of P happened, Ty(A, B) went from V0
% (before) to V1 (at k); W the product of the two confidences, permille
turned(P, Args, Ty, A, B, V0, V1, W0 * W1 / 1000) :- instance(P, Args), change_weight(P, Ty, I, J, V0, V1, _),
    pair_of(Args, I, J, A, B), before(S), holds(S, Ty, A, B, V0, W0), holds(0, Ty, A, B, V1, W1).
% remembered(P, Args, Ty, A, B, V, W): a history condition of a learned P held before k-1 on its
% pair (confidence W, permille, as the summary scores it)
remembered(P, Args, Ty, A, B, V, W) :- instance(P, Args), history_weight(P, Ty, I, J, V, _),
    pair_of(Args, I, J, A, B), held_earlier(Ty, A, B, V, W).
% afforded(P, Args, I, F, W): the object in slot I of a learned P affords F (strength W, permille), a
% weight of P's model (library.lp, afford_weight/4)
afforded(P, Args, I, F, W) :- instance(P, Args), afford_weight(P, I, F, _), pos(Args, I, O), affords(O, F, W).
% candidate(P, Args, X, Y): X = sigma_pre + sigma_post (twice the mean), Y = alpha * A_u
% (phase(Ph, F): phase Ph counts F times; with reasoning=off only the post-conditions count)
phase(pre, 1) :- reasoning != off.
phase(post, 1) :- reasoning != off.
phase(post, 2) :- reasoning = off.
phase(change, 1) :- reasoning != off.
phase(history, 1) :- reasoning != off.
% (a learned affordance weight is the learned counterpart of the cue term: off with it, alpha = 0)
phase(afford, 1) :- alpha != 0.
candidate(P, Args, X, Y) :- instance(P, Args), affordance_term(P, Args, Y),
    X = #sum{ W * U * F, Ph, Ty, A, B, V : transition(P, Args, Ph, Ty, A, B, V, W), pair_of(Args, I, J, A, B),
                                           unit(P, Ph, Ty, I, J, V, U), phase(Ph, F);
              W * U * F, Ph, Ty, A, B, V, against : contrary(P, Args, Ph, Ty, A, B, V, W), pair_of(Args, I, J, A, B),
                                           unit(P, Ph, Ty, I, J, V, U), phase(Ph, F), U < 0;
              W * U * F, change, Ty, A, B, V0, V1 : turned(P, Args, Ty, A, B, V0, V1, W), pair_of(Args, I, J, A, B),
                                           change_unit(P, Ty, I, J, V0, V1, U), phase(change, F);
              W * U * F, history, Ty, A, B, V : remembered(P, Args, Ty, A, B, V, W), pair_of(Args, I, J, A, B),
                                           history_unit(P, Ty, I, J, V, U), phase(history, F);
              W * U * F, afford, I, Fa : afforded(P, Args, I, Fa, W), afford_unit(P, I, Fa, U), phase(afford, F) },
    tau(P, T), X >= 2 * T * sigma_unit.

% ---- the choice ------------------------------------------------------------------------
% The weak constraints rank the candidates: the objective (sigma's margin over the primitive's
% threshold: the same order as sigma where all share tau_feas; a learned threshold is its
% model's bias, a learned margin on the hand-written scale, scale/2 in library.lp), then (on exact ties) the more
% specific primitive, then the first in clingo's order of terms, which best/3 (below)
% computes bottom-up so that the look-ahead can follow the same pick.
{ current(P, Args) : candidate(P, Args, _, _) } 1.
:~ current(P, Args), candidate(P, Args, X, Y), tau(P, T), scale(P, D).
    [-((X - 2 * T * sigma_unit) / D + 2 * Y)@12, current]
:~ current(P, _), conditions(P, N). [-N@11, current]
:~ current(P, Args), not best(0, P, Args). [1@10, current]
score(0, P, Args, (X - 2 * T * sigma_unit) / D + 2 * Y) :- candidate(P, Args, X, Y), tau(P, T), scale(P, D).
evidence(0, Ph, Ty, A, B, V, W) :- current(P, Args), transition(P, Args, Ph, Ty, A, B, V, W).

% ---- argmax, bottom-up: best(T, P, Args) is the top-ranked instance of decision T --------
% (T = 0: current; T > 0: the steps of lookahead.lp). Tuples compare lexicographically:
% top is the best (score, specificity), best the first instance in term order that has it.
top(T, R) :- score(T, _, _, _), R = #max{ (X, N) : score(T, P, Args, X), conditions(P, N) }.
best(T, P, Args) :- top(T, (X, N)), (P, Args) = B,
                    B = #min{ (Q, A) : score(T, Q, A, X), conditions(Q, N) }.
% current is what precedes step 1; its effects are already observed (state 0)
did(0, P, ()) :- best(0, P, _).