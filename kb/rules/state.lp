% =============================================================================
% esec-lam knowledge base :: the observed state
% -----------------------------------------------------------------------------
% Completes the caller's relations: contact and dsr hold for both orders of a
% pair; an ssr value implies its converse for the other order unless the caller
% gave that order explicitly (the schema rejects contact and dsr given twice).
% =============================================================================

% ---- converse values ----------------------------------------------------------
converse(contact, V, V) :- V = (t; n).
converse(dsr, V, V) :- V = (getting_close; moving_apart; stable;
                            halting_together; moving_together; fixed_moving_together).
converse(ssr, on, below).
converse(ssr, above, below).
converse(ssr, below, above).
converse(ssr, inside, around).
converse(ssr, around, inside).
converse(ssr, none, none).

% ---- the two observed states -------------------------------------------------
% holds(S, Ty, A, B, V, W): V is observed with some confidence (UNK never holds); W is the
% confidence the rules score with, credit/3 of the observed one.
holds(S, Ty, A, B, V, C)  :- rel(S, Ty, A, B, V, W), W > 0, V != unk, credit(S, W, C).
holds(S, Ty, B, A, V2, C) :- rel(S, Ty, A, B, V, W), W > 0, converse(Ty, V, V2),
                             not given(S, Ty, B, A), credit(S, W, C).
% credit(S, W, C): the confidence W observed at state S as scored (`scoring`, interface.lp).
%   paper:    as observed (the paper's sigma: perception's noise scales every confidence, and
%             with tau_feas fixed every event goes idle once confidences fall under it);
%   relative: relative to the state's level, its most confident observed relation (W * 1000 / L):
%             a scale common to a state's confidences cancels, a relation as confident as the
%             state's best counts fully, and an absent relation still counts 0 (idle: nothing fits).
% kb/learn/examples.py (state_of) computes the learner's features with the same arithmetic.
level(S, L) :- rel(S, _, _, _, _, _), L = #max{ W : rel(S, _, _, _, V, W), W > 0, V != unk }, L > 0.
credit(S, W, W) :- rel(S, _, _, _, _, W), W > 0, scoring = paper.
credit(S, W, W * 1000 / L) :- rel(S, _, _, _, _, W), W > 0, level(S, L), scoring = relative.
% mean: relative to the mean of the state's observed confidences, at most 1000 (measured, not chosen)
mean_level(S, M / N) :- rel(S, _, _, _, _, _), M = #sum{ W, Ty, A, B : rel(S, Ty, A, B, V, W), W > 0, V != unk },
    N = #count{ Ty, A, B : rel(S, Ty, A, B, V, W), W > 0, V != unk }, N > 0, scoring = mean.
credit(S, W, W * 1000 / L) :- rel(S, _, _, _, _, W), W > 0, mean_level(S, L), W < L, scoring = mean.
credit(S, W, 1000) :- rel(S, _, _, _, _, W), W > 0, mean_level(S, L), W >= L, scoring = mean.
given(S, ssr, A, B) :- rel(S, ssr, A, B, _, _).
% shows(Ty, A, B, V): V held in either state. The rules that do not ask which state or with what
% confidence read this one projection (gringo makes one of its own for every body that leaves those
% arguments anonymous: at N = 40 that is 14,000 auxiliary atoms a sixth of the grounding time).
shows(Ty, A, B, V) :- holds(_, Ty, A, B, V, _).

% ---- the state before the decided event ----------------------------------------
% At the first event there is no previous state: the state itself stands in for it,
% so `current` is the primitive whose whole pattern (pre and post) matches it best.
has_previous :- event(-1, _).
before(-1) :- has_previous.
before(0)  :- not has_previous.
