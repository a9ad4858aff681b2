% =============================================================================
% esec-lam knowledge base :: interface
% -----------------------------------------------------------------------------
% The contract between the facts of one decision (written by `esec-lam kb facts`
% or kb/facts.py) and the rules. Decide `current` by hand, as the reasoner does, with
%   python -m clingo kb/rules/*.lp kb/domains/kitchen/*.lp facts.lp
% (`next` and the rollout are the parts step(i, h) of lookahead.lp, grounded by the reasoner).
% =============================================================================

% ---- input: one decision, two observed states -------------------------------
% State 0 is the decided event k, state -1 the event k-1 (absent at the first event).
%   event(S, K)              state S is event K of the chain
%   object(O)                an object (the caller's id mapped to a constant)
%   category(O, C)           its category (a constant, e.g. cup, bean_green)
%   score(O, W)              its detection score, permille
%   rel(S, Ty, A, B, V, W)   relation Ty(A, B) = V at state S, confidence W permille;
%                            Ty in {contact, ssr, dsr}; contact values are t / n / unk.
%                            An absent relation is UNK with confidence 0.
%   affordance_given(O, F, W)  the caller overrides affordance F of O (permille)
%   past(Ty, A, B, V, W)     Ty(A, B) = V was observed at some event before k-1 (events
%                            0..k-2), W its highest confidence there (permille); what a learned
%                            library's history conditions read (state.lp, held_earlier/5)
#defined event/2.
#defined object/1.
#defined category/2.
#defined score/2.
#defined rel/6.
#defined affordance_given/3.
#defined past/5.

% ---- knowledge written by experts (core files and domain overlays) ----------
%   signature(P, R1, R2) / signature(P, R1, R2, R3)  primitive P and the role of each argument
%   pre(P, Ty, I, J, V) / post(P, Ty, I, J, V)        Ty(arg I, arg J) = V before / after P
%   cue(P, I, F)                                      affordance F of arg I makes P more plausible
%   prior(P0, P, W)                                   psi: P(P follows P0), permille (generated)
%   affords_category(C, F, W)                         affordance prior of a category, permille
%   role_category(C, R)                               role prior of a category
%   fixture_category(C)                               a surface that stays put (table, shelf):
%                                                     context, never a patient (roles.lp)
#defined signature/3.
#defined signature/4.
#defined pre/5.
#defined post/5.
#defined cue/3.
#defined prior/3.
#defined affords_category/3.
#defined role_category/2.
#defined fixture_category/1.

% ---- constants (change here or with -c NAME=VALUE) ---------------------------
% rollout     greedy: each step is decided in the state the steps before it predict;
%             joint: all steps share one priority, the best plan as a whole wins.
% tau_feas    feasibility threshold on sigma, permille (paper: tau_feas).
% gamma       weight of the transition prior psi, permille (paper: gamma); 1000: psi counts
%             as much as sigma, which the scenario table of the tests supports.
% alpha       weight of the affordance cue term, permille (soft bias, never exclusion).
% effect_conf confidence given to a relation predicted by a post-condition, permille.
% roles       on: argument slots are filled by the inferred roles; off (ablation, evaluation
%             experiment 4): every object fills every slot.
% reasoning   on: current is scored on its pre-conditions before and post-conditions after;
%             off (ablation): on the post-conditions that hold at k alone (counted twice),
%             a direct state -> action mapping.
% scoring     relative (default): a relation's confidence is scored relative to its state's most
%             confident observed relation, so a uniform fall of perception's confidences cancels;
%             paper: as observed (the paper's formulation, for the replication). state.lp, holds/6 and credit_scale/3.
% sigma_unit  integer unit of one condition set: 2520 = lcm(1..10), so sigma is exact
%             for up to 10 pre- (or post-) conditions per primitive (kb check enforces it).
% (Names of constants are replaced everywhere, so none may be a category: not `scale`.)
#const rollout = greedy.
#const tau_feas = 600.
#const gamma = 1000.
#const alpha = 100.
#const effect_conf = 900.
#const sigma_unit = 2520.
#const roles = on.
#const reasoning = on.
#const scoring = relative.

% ---- output -----------------------------------------------------------------
%   current(P, Args)            the transition that just happened (idle: none shown)
%   candidate(P, Args, X, Y)    every feasible current instance: X = 2*sigma, Y = affordance
%                               term, both in units of sigma_unit*1000 (for alternatives)
%   rank(P, Args, M)            what `current` ranks each candidate by (decide.lp's score of
%                               step 0: the margin over its threshold, on the shared scale)
%   choose(T, P, Args)          the primitive of step T (T = 1 is `next`)
%   next_ranked(T, P, Args, X, N)  every candidate of `next` (T = 1, greedy mode) with its score X
%                               in units and its conditions N (the tie-break): next's ranked list
%   gain(T, Part, X)            what step T scored: Part in {sigma(Ty, A, B), prior, affordance}
%   effect(T, Ty, A, B, V)      the relations step T sets (its post-conditions)
%   evidence(T, Ph, Ty, A, B, V, W)  the satisfied conditions behind current (T = 0) and
%                               step T: Ty(A, B) = V held with confidence W (Ph: pre/post)
%   role(O, R)                  roles inferred for this decision
#show current/2.
#show candidate/4.
#show rank(P, Args, M) : score(0, P, Args, M).
#show choose/3.
#show gain/3.
#show next_ranked/5.
#show effect/5.
#show evidence/7.
#show role/2.
