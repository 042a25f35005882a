% The qualitative vocabulary of releasing actions.
%
% Every atom carries the state S it speaks of (the example's start or end, or a
% sample id when many releases are checked in one solve), so one grounding
% describes thousands of states.  holds(S, P) says that property P is true in S.
%
% Primitive facts, extracted from the simulator by sbaes.logic.facts; all
% integers (mm, mrad, mm/s, thousandths of a unit vector):
%   state(S).                 released(S, O).
%   kind(B, K).               K: object surface container floor (the same in every state)
%   pos(S, B, X, Y, Z).       centre of mass of body B
%   contact(S, O, B, N).      O touches B; N = z of the contact normal from B towards O
%   support(S, O, B, G).      B is the first body straight below O, G the vertical gap to it
%   tilt(S, O, T).            angle of O's symmetry axis against the vertical
%   speed(S, O, K, V).        peak point speed of O in the K-th fifth of the rest window
%   grasped(S, O).            O is still in the gripper
%   cavity(C, X1, Y1, Z1, X2, Y2, Z2).     the inner volume of (static) container C
%   moved(S, B, D).           clutter object B is D away from where it stood
%   observed(S, O, X, Y, Z, T, V).         compact form for batches: centre, tilt and peak
%                                          speed over the window in one fact (clingo parses
%                                          one wide fact faster than four narrow ones)
% Parameters (facts from domain/physics.yaml):
%   rest_speed(V).  upright_tolerance(T).  support_normal(N).  right_angle(A).
%   stay_tolerance(T).

released(S, O)          :- observed(S, O, _, _, _, _, _).
pos(S, O, X, Y, Z)      :- observed(S, O, X, Y, Z, _, _).
tilt(S, O, T)           :- observed(S, O, _, _, _, T, _).
speed(S, O, 0, V)       :- observed(S, O, _, _, _, _, V).

holds(S, held(O))        :- grasped(S, O).

holds(S, touching(O, B)) :- contact(S, O, B, _).

% Resting on a support: touching it with a contact normal within the support
% slope of the vertical (a wall or an edge does not carry the object).
holds(S, on(O, B))       :- contact(S, O, B, N), support_normal(Min), N >= Min,
                            kind(B, K), K != floor, not grasped(S, O).

holds(S, on_floor(O))    :- contact(S, O, B, _), kind(B, floor).

% Straight above: the first body below the object, with a gap between them.
holds(S, above(O, B))    :- support(S, O, B, G), G > 0, kind(B, K), K != floor.

% Inside: the centre of mass lies within the container's inner volume.
holds(S, inside(O, C))   :- released(S, O), pos(S, O, X, Y, Z),
                            cavity(C, X1, Y1, Z1, X2, Y2, Z2),
                            X1 <= X, X <= X2, Y1 <= Y, Y <= Y2, Z1 <= Z, Z <= Z2.

% At rest: the object has been observed over the whole rest window and its
% point speed never exceeded the rest speed.  A held object is not "at rest".
moving(S, O)             :- speed(S, O, _, V), rest_speed(T), V > T.
observed(S, O)           :- speed(S, O, _, _).
holds(S, at_rest(O))     :- observed(S, O), not moving(S, O), not grasped(S, O).

% Stays: another object on the surface was not knocked out of place.
holds(S, stays(B))       :- moved(S, B, D), stay_tolerance(T), D <= T.

% Upright: the symmetry axis (a die: any face normal) close to the vertical;
% lying: close to horizontal.
holds(S, upright(O))     :- tilt(S, O, T), upright_tolerance(Tol), T <= Tol.
holds(S, lying(O))       :- tilt(S, O, T), upright_tolerance(Tol), right_angle(A), T >= A - Tol.

