% Can any end state meet the postcondition?  With vocabulary.lp and
% postconditions.lp, over one abstract state s: every primitive fact the
% vocabulary reads is guessed among values on both sides of each of its
% thresholds, so an effect no release can bring about (lying and upright, held
% and at rest, inside a surface) has no answer set.
%
% Input facts: released_object(O), kind(B, K), cavity/7, clutter(B), the
% vocabulary's parameters, effect/1, effect_not/1, end/1.

sample(s).

coordinate(X, Y, Z)   :- cavity(_, X1, Y1, Z1, X2, Y2, Z2),
                         X = (X1 + X2) / 2, Y = (Y1 + Y2) / 2, Z = (Z1 + Z2) / 2.
coordinate(-1000000, -1000000, -1000000).
tilt_value(0).
tilt_value(T)         :- upright_tolerance(T).
tilt_value(A - T)     :- right_angle(A), upright_tolerance(T).
tilt_value(A)         :- right_angle(A).
speed_value(0).
speed_value(V + 1)    :- rest_speed(V).
normal_value(0).
normal_value(1000).
gap_value(0).
gap_value(1).

1 { observed(s, O, X, Y, Z, T, V) : coordinate(X, Y, Z), tilt_value(T), speed_value(V) } 1
                      :- released_object(O).
{ grasped(s, O) }     :- released_object(O).
{ contact(s, O, B, N) : normal_value(N) } 1 :- released_object(O), kind(B, _), B != O.
{ support(s, O, B, G) : kind(B, _), B != O, gap_value(G) } 1 :- released_object(O).
1 { moved(s, B, 0); moved(s, B, T + 1) } 1 :- clutter(B), stay_tolerance(T).

:- not success(s).

#show.
