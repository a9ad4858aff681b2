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
% holds(S, Ty, A, B, V, C): V is observed with some confidence (UNK never holds); C is the
% confidence W observed as the rules score it (`scoring`, interface.lp): W * N / D, at most 1000,
% with credit_scale(S, N, D) of the state:
%   paper:    N = D = 1, as observed (the paper's sigma: perception's noise scales every confidence,
%             and with tau_feas fixed every event goes idle once confidences fall under it);
%   relative: relative to the state's level L, its most confident observed relation (1000 / L):
%             a scale common to a state's confidences cancels, a relation as confident as the
%             state's best counts fully, and an absent relation still counts 0 (idle: nothing fits).
% kb/scoring.py (credit) and kb/learn/examples.py (state_of) compute the same arithmetic.
holds(S, Ty, A, B, V, W * N / D) :- rel(S, Ty, A, B, V, W), W > 0, V != unk, credit_scale(S, N, D),
                                    W * N <= 1000 * D.
holds(S, Ty, A, B, V, 1000)      :- rel(S, Ty, A, B, V, W), W > 0, V != unk, credit_scale(S, N, D),
                                    W * N > 1000 * D.
holds(S, Ty, B, A, V2, W * N / D) :- rel(S, Ty, A, B, V, W), W > 0, converse(Ty, V, V2), not given(S, Ty, B, A),
                                     credit_scale(S, N, D), W * N <= 1000 * D.
holds(S, Ty, B, A, V2, 1000)      :- rel(S, Ty, A, B, V, W), W > 0, converse(Ty, V, V2), not given(S, Ty, B, A),
                                     credit_scale(S, N, D), W * N > 1000 * D.
% (the scale is a fact of the state, one instance per state, `event(S, _)`: a body that read
% `rel(S, ...)` would make one instance per relation, each counting every relation of the state,
% and an explanation that needs the scale would derive every one of them)
credit_scale(S, 1, 1) :- event(S, _), scoring = paper.
level(S, L) :- event(S, _), L = #max{ W : rel(S, _, _, _, V, W), W > 0, V != unk }, L > 0.
credit_scale(S, 1000, L) :- level(S, L), scoring = relative.
% mean: relative to the mean of the state's observed confidences, at most 1000 (measured, not chosen)
mean_level(S, M / N) :- event(S, _), M = #sum{ W, Ty, A, B : rel(S, Ty, A, B, V, W), W > 0, V != unk },
    N = #count{ Ty, A, B : rel(S, Ty, A, B, V, W), W > 0, V != unk }, N > 0, scoring = mean.
credit_scale(S, 1000, L) :- mean_level(S, L), scoring = mean.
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

% ---- what held before the previous state -----------------------------------------
% held_earlier(Ty, A, B, V, C): V was observed at some event before k-1 (past/5, one value per
% pair and value with its highest confidence), completed and scored as a state is: the summary's
% level is its most confident value. Grounded only where a learned library has history conditions
% (library.lp, recalling/0); kb/learn/examples.py (history_of) computes the same arithmetic.
past_scale(1, 1) :- recalling, scoring = paper, past(_, _, _, _, _).
past_level(L) :- recalling, L = #max{ W : past(_, _, _, V, W), W > 0, V != unk }, L > 0.
past_scale(1000, L) :- past_level(L), scoring = relative.
past_mean(M / N) :- recalling, scoring = mean, M = #sum{ W, Ty, A, B, V : past(Ty, A, B, V, W), W > 0, V != unk },
    N = #count{ Ty, A, B, V : past(Ty, A, B, V, W), W > 0, V != unk }, N > 0.
past_scale(1000, L) :- past_mean(L), scoring = mean.
past_given(ssr, A, B) :- past(ssr, A, B, _, _), recalling.
recalled(Ty, A, B, V, W * N / D) :- past(Ty, A, B, V, W), W > 0, V != unk, past_scale(N, D), W * N <= 1000 * D.
recalled(Ty, A, B, V, 1000)      :- past(Ty, A, B, V, W), W > 0, V != unk, past_scale(N, D), W * N > 1000 * D.
recalled(Ty, B, A, V2, W * N / D) :- past(Ty, A, B, V, W), W > 0, V != unk, converse(Ty, V, V2), past_scale(N, D),
                                     W * N <= 1000 * D, not past_given(Ty, B, A).
recalled(Ty, B, A, V2, 1000)      :- past(Ty, A, B, V, W), W > 0, V != unk, converse(Ty, V, V2), past_scale(N, D),
                                     W * N > 1000 * D, not past_given(Ty, B, A).
% (a value recalled both as given and as the converse of the other order counts once, at its best)
held_earlier(Ty, A, B, V, M) :- recalled(Ty, A, B, V, _), M = #max{ W : recalled(Ty, A, B, V, W) }.
