% =============================================================================
% esec-lam knowledge base :: candidate instances (relevance filtering)
% -----------------------------------------------------------------------------
% instance(P, Args): a binding of primitive P's argument slots to objects that is
% worth scoring. A binding is built only along object pairs on which one of P's
% conditions can hold, and only with objects that fit their slots:
%   * a pre-condition value that is observed, or that the look-ahead can produce
%     (the effect of another candidate among the engaged objects, see below);
%   * a post-condition value that appeared between the two observed states.
% Cost therefore grows with the relevant pairs, not with N^2.
% =============================================================================

% The library in effect (primitive/1, arity/2, slot/3, cond/6: hand-written or learned) is
% derived by library.lp.

% ---- engagement: what the look-ahead follows ------------------------------------------
% An object is engaged when a manipulator touches it or moves relative to it in a
% telling way, or when it touches or contains such an object (its support, its
% recipient). A fixture (roles.lp) the manipulator touches is no focus: a hand resting
% on the table does not engage everything on the table. Effects are propagated only among engaged objects, so a scene's
% resting distractors add candidates for what is observed of them, nothing more.
engaging(contact, t).
engaging(dsr, V) :- V = (getting_close; moving_apart; halting_together;
                         moving_together; fixed_moving_together).
related(contact, t).
related(ssr, V) :- V = (on; inside; above; below; around).
engaged(M) :- role(M, manipulator).
focus(O) :- role(M, manipulator), shows(Ty, M, O, V), engaging(Ty, V), not role(O, manipulator),
            not fixture(O).
engaged(O) :- focus(O).
engaged(X) :- focus(O), shows(Ty, O, X, V), related(Ty, V).

% ---- values the look-ahead can produce ------------------------------------------------------
reachable(Ty, A, B, V) :- effect_of(_, _, Ty, A, B, V), engaged(A), engaged(B).

% ---- links between argument slots -----------------------------------------------------------
link(P, I, J, A, B) :- cond(P, pre, Ty, I, J, V), slot(P, I, R), fills(A, R), slot(P, J, S), fills(B, S),
                       shows(Ty, A, B, V).
link(P, I, J, A, B) :- cond(P, pre, Ty, I, J, V), slot(P, I, R), fills(A, R), slot(P, J, S), fills(B, S),
                       reachable(Ty, A, B, V).
link(P, I, J, A, B) :- cond(P, post, Ty, I, J, V), slot(P, I, R), fills(A, R), slot(P, J, S), fills(B, S),
                       holds(0, Ty, A, B, V, _), has_previous, not holds(-1, Ty, A, B, V, _).
% a learned change of positive weight links the pair on which it happened
link(P, I, J, A, B) :- change_weight(P, Ty, I, J, V0, V1, W), W > 0, slot(P, I, R), fills(A, R), slot(P, J, S),
                       fills(B, S), before(T), holds(T, Ty, A, B, V0, _), holds(0, Ty, A, B, V1, _).
link(P, J, I, B, A) :- link(P, I, J, A, B).

% ---- bindings -------------------------------------------------------------------------------
% A three-argument primitive is bound through two linked pairs, or through one pair whose
% conditions alone could reach tau_feas (then the third slot is any object that fits it):
% bindings left out can never be feasible, so the filter loses nothing. "Could" counts the
% conditions that can hold on the pair: those observed on it (in either state), or, where the
% look-ahead can set one of them on it, all of them. (A pair of a dense scene always shows some
% condition, contact n between things apart, so counting only that a pair is linked bound
% every patient to every support.)
% (share: the weight of a pair's conditions in its phase, permille)
share(P, Ph, I, J, M * 1000 / N) :- cond(P, Ph, _, I, J, _), I < J,
    M = #sum{ W, Ty, V : weight(P, Ph, Ty, I, J, V, W) }, N = #sum{ W, Ty, X, Y, V : weight(P, Ph, Ty, X, Y, V, W) }.
% (alone, seen, strong bind three-argument primitives only: a two-argument one is bound by its link)
alone(P, I, J) :- share(P, pre, I, J, S), tau(P, T), S >= T, not learned(P), arity(P, 3).
% (a learned primitive's score is linear, its threshold a bias: any pair of its conditions may bind it)
alone(P, I, J) :- learned(P), arity(P, 3), cond(P, _, _, I, J, _), I < J.
alone(P, I, J) :- learned(P), arity(P, 3), change_weight(P, _, I, J, _, _, W), W > 0, I < J.
strong(P, I, J, A, B) :- learned(P), alone(P, I, J), seen(P, I, J, A, B).
seen(P, I, J, A, B) :- learned(P), alone(P, I, J), link(P, I, J, A, B).
alone(P, I, J) :- cond(P, _, _, I, J, _), I < J, arity(P, 3), tau(P, T), not learned(P),
    #sum{ S, Ph : share(P, Ph, I, J, S) } >= 2 * T.
% seen(P, I, J, A, B): the pair (A, B) may make (I, J) of P strong. A pair scores the shares of the
% distinct conditions it shows, so a hand-written primitive's pair reaches its threshold either on one
% condition whose own shares reach it (sufficient/5) or on two or more: a pair that shows a single
% insufficient condition (contact n between things apart, dsr stable: almost every pair of a dense
% scene) is never strong, and is not seen, so no aggregate is grounded for it. A learned pair is
% strong on any condition (above). Exact: the strong pairs are those of scoring every pair that
% shows any condition. (phase_weight: the weight of a phase's conditions; value_share: one
% condition's share of it, rounded up as observed/7 rounds)
phase_weight(P, Ph, N) :- weight(P, Ph, _, _, _, _, _), N = #sum{ W, Ty, X, Y, V : weight(P, Ph, Ty, X, Y, V, W) }.
value_share(P, Ph, I, J, Ty, V, (W * 1000 + N - 1) / N) :- alone(P, I, J), weight(P, Ph, Ty, I, J, V, W),
    phase_weight(P, Ph, N), not learned(P).
sufficient(P, I, J, Ty, V) :- value_share(P, pre, I, J, Ty, V, S), tau(P, T), S >= T.
sufficient(P, I, J, Ty, V) :- value_share(P, _, I, J, Ty, V, _), tau(P, T),
    #sum{ S, Ph : value_share(P, Ph, I, J, Ty, V, S) } >= 2 * T.
pair_cond(P, I, J, Ty, V) :- alone(P, I, J), cond(P, _, Ty, I, J, V).
seen(P, I, J, A, B) :- sufficient(P, I, J, Ty, V), slot(P, I, R), fills(A, R), slot(P, J, Q), fills(B, Q),
                       shows(Ty, A, B, V).
seen(P, I, J, A, B) :- pair_cond(P, I, J, Ty, V), pair_cond(P, I, J, Ty2, V2), (Ty, V) < (Ty2, V2),
                       slot(P, I, R), fills(A, R), slot(P, J, Q), fills(B, Q),
                       shows(Ty, A, B, V), shows(Ty2, A, B, V2), not learned(P).
seen(P, I, J, A, B) :- learned(P), pair_cond(P, I, J, Ty, V), slot(P, I, R), fills(A, R), slot(P, J, Q),
                       fills(B, Q), shows(Ty, A, B, V).
% observed(P, Ph, I, J, A, B, S): the weight of P's conditions of phase Ph on (I, J) that (A, B)
% shows, permille rounded up (a bound: it must not fall short of what the pair can score)
pair_phase(P, Ph, I, J) :- alone(P, I, J), cond(P, Ph, _, I, J, _).
observed(P, Ph, I, J, A, B, (M * 1000 + N - 1) / N) :- seen(P, I, J, A, B), pair_phase(P, Ph, I, J),
    phase_weight(P, Ph, N), M = #sum{ W, Ty, V : weight(P, Ph, Ty, I, J, V, W), shows(Ty, A, B, V) }.
strong(P, I, J, A, B) :- alone(P, I, J), observed(P, pre, I, J, A, B, S), tau(P, T), S >= T.
strong(P, I, J, A, B) :- alone(P, I, J), seen(P, I, J, A, B), arity(P, 3), tau(P, T),
    #sum{ S, Ph : observed(P, Ph, I, J, A, B, S) } >= 2 * T.
strong(P, I, J, A, B) :- alone(P, I, J), cond(P, pre, Ty, I, J, V), slot(P, I, R), fills(A, R), slot(P, J, Q),
                         fills(B, Q), reachable(Ty, A, B, V).
instance(P, (A, B)) :- arity(P, 2), link(P, 1, 2, A, B), A != B.
instance(P, (A, B, C)) :- arity(P, 3), link(P, 1, 2, A, B), link(P, 2, 3, B, C), A != C.
instance(P, (A, B, C)) :- arity(P, 3), link(P, 1, 2, A, B), link(P, 1, 3, A, C), B != C.
instance(P, (A, B, C)) :- arity(P, 3), link(P, 1, 3, A, C), link(P, 2, 3, B, C), A != B.
instance(P, (A, B, C)) :- strong(P, 2, 3, B, C), slot(P, 1, R), fills(A, R), A != B, A != C.
instance(P, (A, B, C)) :- strong(P, 1, 3, A, C), slot(P, 2, R), fills(B, R), B != A, B != C.
instance(P, (A, B, C)) :- strong(P, 1, 2, A, B), slot(P, 3, R), fills(C, R), C != A, C != B.

% pos(Args, I, O): the object in slot I
pos((A, B), 1, A) :- instance(_, (A, B)).
pos((A, B), 2, B) :- instance(_, (A, B)).
pos((A, B, C), 1, A) :- instance(_, (A, B, C)).
pos((A, B, C), 2, B) :- instance(_, (A, B, C)).
pos((A, B, C), 3, C) :- instance(_, (A, B, C)).
% pair_of(Args, I, J, A, B): the objects in slots I and J. Every condition over a pair of slots is
% matched through it: with pos/3 joined twice in a rule, gringo may enumerate every binding that holds
% an object before the rule's own binding is known (the learned next model's terms in lookahead.lp
% took 3-4 s each of one 40-object decision so; through pair_of, well under 0.1 s).
pair_of(Args, I, J, A, B) :- pos(Args, I, A), pos(Args, J, B).

% ---- conditions of each instance, over objects ------------------------------------------------
pre_of(P, Args, Ty, A, B, V)  :- instance(P, Args), cond(P, pre, Ty, I, J, V),
                                 pair_of(Args, I, J, A, B).
post_of(P, Args, Ty, A, B, V) :- instance(P, Args), cond(P, post, Ty, I, J, V),
                                 pair_of(Args, I, J, A, B).
% an effect also sets the converse relation of the other order
effect_of(P, Args, Ty, A, B, V)  :- post_of(P, Args, Ty, A, B, V).
effect_of(P, Args, Ty, B, A, V2) :- post_of(P, Args, Ty, A, B, V), converse(Ty, V, V2).
