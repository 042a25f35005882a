% The postcondition check of a releasing action.
%
% Input facts:
%   effect(P).  effect_not(P).   the operator's effects, ground with the object and target
%   end(P).                      the example simulation's end sentence (description.lp)
%   sample(S).                   each release to check; its end state as vocabulary facts
%   explain.                     also show why samples failed
% With vocabulary.lp, for every sample S: success(S), or (with explain)
% failed(S, P) for each required P that does not hold or forbidden P that does.

% What a successful release must bring about: the operator's effects and all
% that the example ended with (the example shows the desired behaviour).
required(P)  :- effect(P).
required(P)  :- end(P).
forbidden(P) :- effect_not(P).

failed(S, P) :- sample(S), required(P), not holds(S, P).
failed(S, P) :- sample(S), forbidden(P), holds(S, P).
success(S)   :- sample(S), not failed(S, _).

#show required/1.
#show forbidden/1.
#show success/1.
#show failed(S, P) : failed(S, P), explain.
