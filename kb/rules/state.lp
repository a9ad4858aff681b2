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
% holds(S, Ty, A, B, V, W): V is observed with some confidence (UNK never holds)
holds(S, Ty, A, B, V, W)  :- rel(S, Ty, A, B, V, W), W > 0, V != unk.
holds(S, Ty, B, A, V2, W) :- rel(S, Ty, A, B, V, W), W > 0, converse(Ty, V, V2),
                             not given(S, Ty, B, A).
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
