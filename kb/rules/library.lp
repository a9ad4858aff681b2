% =============================================================================
% esec-lam knowledge base :: the primitive library in effect
% -----------------------------------------------------------------------------
% A primitive is written by hand (primitives.lp and the domains' overlays:
% signature/3,4, pre/5, post/5; every condition weighs the same and the primitive
% is feasible from tau_feas) or learned from labelled chains (`esec-lam kb learn`
% writes a file of its own, added on top with `--rules` or shipped in a domain):
%   learned(P)                  the learned definition of P replaces any written by hand
%   bind(P, I, R)               argument slot I of P is of kind R (its signature)
%   pre(P, Ty, I, J, V, W)      a pre-condition of weight W (permille, a log-odds); W < 0: a
%   post(P, Ty, I, J, V, W)     relation that argues against P where it holds (against/7)
%   change(P, Ty, I, J, V0, V1, W)  a transition of weight W (W < 0: against P): Ty(I, J) was V0
%                               before and is V1 after (V0 = V1: it stayed), worth W times the
%                               product of the two confidences (change_weight/7)
%   history(P, Ty, I, J, V, W)  a weight W where Ty(I, J) = V held at some event before k-1 (the
%                               chain so far: an approach comes before anything was touched, a
%                               retreat after), worth W times its confidence there (held_earlier/5,
%                               state.lp; history_weight/6)
%   afford(P, I, F, W)          a weight W where the object in slot I affords F, worth W times the
%                               affordance's strength (affords/3, affordances.lp; afford_weight/4):
%                               `kb learn` writes W < 0 only, what P is not done to (open: not to
%                               what is graspable), so that what an object affords never makes an
%                               instance feasible alone; no binding, no effect
%   threshold(P, T)             P is feasible from sigma >= T (permille); any P may have one
%   learned_for(C)              the manipulator categories of the demonstrations: a learned file a
%                               domain ships (domains/D/learned/) decides the chains with an object of
%                               category C, the hand-written library every other (kb/knowledge.py)
% A learned primitive's score is linear, as the model it was fitted as (kb/learn/induce.py):
% its weights are not shared out over its conditions (decide.lp, unit/7), and its
% threshold is its bias: it is feasible where the weighted sum of what holds reaches 2T.
%   margin_scale(D)             a learned margin is worth 1/D of a hand-written one (calibrated on
%                               the training chains; below)
%   learned_prior(P0, P, W)     psi from the label sequences as 1000 ln psi (<= 0, log-linear
%                               with the learned scores); where given, replaces prior/3
%   next_pre(P, Ty, I, J, V, W), next_after(P0, P, W), next_bias(P, B)
%                               a learned model of `next` (kb/learn/following.py): P after P0 from the
%                               state reached; where given, lookahead.lp ranks the learned primitives
%                               by it (next_model, next_weight/6 and next_follow/3 below)
%   next_before(P, Ty, I, J, V, W), next_change(P, Ty, I, J, V0, V1, W)
%                               the same model's weights on the state before (S_k-1) and on the
%                               transition S_k-1 -> S_k (the product of the two confidences); read
%                               by `next` (step 1) only: later steps have no observed transition
%   next_target(P, C, W)        the same model's weight of P done to an object of category C (slot 2)
%   next_trust(T)               next's weight after the current counts only where the current leads
%                               every other primitive by T permille of a decision score (next_gate/1)
% The other rules read only what this file derives: primitive/1, arity/2, slot/3,
% cond/6, weight/7, against/7, change_weight/7, history_weight/6, recalling/0, afford_weight/4, tau/2, scale/2, psi/3 and next_model/0,
% next_weight/6, next_before_weight/6, next_change_weight/7, next_history/0, next_follow/3, next_object/3,
% next_offset/2, next_gate/1.
% =============================================================================
#defined learned/1.
#defined bind/3.
#defined pre/6.
#defined post/6.
#defined threshold/2.
#defined change/7.
#defined history/6.
#defined afford/4.
#defined learned_prior/3.
#defined margin_scale/1.
#defined next_pre/6.
#defined next_after/3.
#defined next_bias/2.
#defined next_before/6.
#defined next_change/7.
#defined next_trust/1.
#defined next_target/3.
#defined learned_for/1.

primitive(P) :- signature(P, _, _).
primitive(P) :- signature(P, _, _, _).
primitive(P) :- learned(P).

% ---- argument slots: arity(P, N), slot(P, I, R) -------------------------------------
arity(P, 2) :- signature(P, _, _), not learned(P).
arity(P, 3) :- signature(P, _, _, _), not learned(P).
arity(P, N) :- learned(P), N = #max{ I : bind(P, I, _) }.
slot(P, 1, R) :- signature(P, R, _), not learned(P).
slot(P, 2, R) :- signature(P, _, R), not learned(P).
slot(P, 1, R) :- signature(P, R, _, _), not learned(P).
slot(P, 2, R) :- signature(P, _, R, _), not learned(P).
slot(P, 3, R) :- signature(P, _, _, R), not learned(P).
slot(P, I, R) :- bind(P, I, R), learned(P).

% ---- conditions: cond(P, Ph, Ty, I, J, V) of phase Ph (pre or post), weight/7 -----------
cond(P, pre, Ty, I, J, V)  :- pre(P, Ty, I, J, V), not learned(P).
cond(P, post, Ty, I, J, V) :- post(P, Ty, I, J, V), not learned(P).
% (a learned condition of negative weight is no condition of P: it binds nothing and is no
% effect; against(P, Ph, Ty, I, J, V, W) counts W against P where it holds)
cond(P, pre, Ty, I, J, V)  :- pre(P, Ty, I, J, V, W), learned(P), W > 0.
cond(P, post, Ty, I, J, V) :- post(P, Ty, I, J, V, W), learned(P), W > 0.
weight(P, Ph, Ty, I, J, V, 1000) :- cond(P, Ph, Ty, I, J, V), not learned(P).
weight(P, pre, Ty, I, J, V, W)   :- pre(P, Ty, I, J, V, W), learned(P), W > 0.
weight(P, post, Ty, I, J, V, W)  :- post(P, Ty, I, J, V, W), learned(P), W > 0.
against(P, pre, Ty, I, J, V, -W)  :- pre(P, Ty, I, J, V, W), learned(P), W < 0.
against(P, post, Ty, I, J, V, -W) :- post(P, Ty, I, J, V, W), learned(P), W < 0.
% (a change binds P along its pair where it happened, candidates.lp; it is no effect)
change_weight(P, Ty, I, J, V0, V1, W) :- change(P, Ty, I, J, V0, V1, W), learned(P), W != 0.
afford_weight(P, I, F, W) :- afford(P, I, F, W), learned(P), W != 0.
history_weight(P, Ty, I, J, V, W) :- history(P, Ty, I, J, V, W), learned(P), W != 0.
% (where no primitive reads the chain's history, state.lp grounds none of it)
recalling :- history_weight(_, _, _, _, _, _).

% ---- feasibility threshold and transition prior ------------------------------------------
tau(P, T) :- primitive(P), threshold(P, T).
tau(P, tau_feas) :- primitive(P), not threshold(P, _).
learned_priors :- learned_prior(_, _, _).
psi(P0, P, W) :- prior(P0, P, W), not learned_priors.
psi(P0, P, W) :- learned_prior(P0, P, W).

% ---- one scale for the margins of both kinds --------------------------------------------
% A hand-written margin (2 sigma - 2 tau_feas) lies in [0, 2(1000 - tau_feas)] permille; a learned
% one (the model's logit over its bias) in [0, R], R the largest margin any learned primitive can
% reach (per relation and state one value holds: the best of its values counts). `current` ranks
% a learned margin divided by scale(P, D), D the least integer that brings R within the
% hand-written range: either library's full evidence is worth the same, and the order within each
% library is its own (the learned model's argmax among its primitives, sigma's among the rest).
% Without it a learned logit (up to ~8) outranks any hand-written margin (at most 0.8) whatever
% the hand-written primitive accounts for.
best_value(P, Ph, Ty, I, J, M) :- learned(P), weight(P, Ph, Ty, I, J, _, _),
    M = #max{ W, V : weight(P, Ph, Ty, I, J, V, W) }.
best_change(P, Ty, I, J, M) :- change_weight(P, Ty, I, J, _, _, _),
    M = #max{ W, V0, V1 : change_weight(P, Ty, I, J, V0, V1, W) }.
% (an object affords several things at once: every positive affordance weight of a slot may count)
% (several values of one pair may have held before k-1: every positive history weight may count)
reach(P, S - 2 * T) :- learned(P), tau(P, T), S = #sum{ M, Ph, Ty, I, J : best_value(P, Ph, Ty, I, J, M);
                                                       M, change, Ty, I, J : best_change(P, Ty, I, J, M), M > 0;
                                                       W, history, Ty, I, J, V : history_weight(P, Ty, I, J, V, W), W > 0;
                                                       W, afford, I, F : afford_weight(P, I, F, W), W > 0 }.
learned_reach(R) :- learned(_), R = #max{ S : reach(_, S) }.
headroom(2 * (1000 - tau_feas)).
% `kb learn` calibrates D on its training chains (margin_scale/1, kb/learn/library.py): the largest
% D at which no training event the model decides right goes to a hand-written primitive, at most
% the D of the ranges; a learned file without it gets the D of the ranges.
scale(P, 1) :- primitive(P), not learned(P).
scale(P, D) :- learned(P), margin_scale(D).
scale(P, (R + H - 1) / H) :- learned(P), not margin_scale(_), learned_reach(R), headroom(H), R > H.
scale(P, 1) :- learned(P), not margin_scale(_), learned_reach(R), headroom(H), R <= H.

% ---- the learned model of next ----------------------------------------------------------
next_model :- next_bias(P, _), learned(P).
next_weight(P, Ty, I, J, V, W) :- next_pre(P, Ty, I, J, V, W), learned(P), W != 0.
next_before_weight(P, Ty, I, J, V, W) :- next_before(P, Ty, I, J, V, W), learned(P), W != 0.
next_change_weight(P, Ty, I, J, V0, V1, W) :- next_change(P, Ty, I, J, V0, V1, W), learned(P), W != 0.
% (where the model reads neither, the look-ahead grounds no state before S_k for it)
next_history :- next_before_weight(_, _, _, _, _, _).
next_history :- next_change_weight(_, _, _, _, _, _, _).
next_gate(T) :- next_trust(T), next_model, T > 0.
next_follow(P0, P, W) :- next_after(P0, P, W), learned(P).
next_object(P, C, W) :- next_target(P, C, W), learned(P), W != 0.
next_offset(P, B) :- next_bias(P, B), learned(P).
