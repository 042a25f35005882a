% Safe releasing states, for planners: include this file with safe_region.lp.
%
% Facts (written by `sbaes export`, integers in mm and mrad; docs/planning.md):
%   safe_box(Op, O, S, B).              box B of the region "all" of operator Op
%   safe_box_size(Op, O, S, Sz, B).     box B of the region of size category Sz
%   safe_interval(B, D, Lo, Hi).        B's closed interval on parameter D
%   safe_dim(Op, O, S, Rg, D).          D is one of region Rg's dims (Rg: all, small, ...)
%   release_limit(Op, O, S, D, Lo, Hi).           the limits common to all sizes
%   release_limit_size(Op, O, S, Sz, D, Lo, Hi).  the limits at size category Sz
% Input (the planner's): release_candidate(O, S, X, Y, Z, R, P, W).
% Derived:
%   safe_release(O, S, X, Y, Z, R, P, W)           the candidate is in the region "all"
%   safe_release_size(O, S, Sz, X, Y, Z, R, P, W)  ... in the region of size category Sz
% A state is safe iff it is within the limits and inside at least one box on that
% box's dims; parameters outside the dims are free within the limits.

#defined release_candidate/8.
#defined safe_box/4.
#defined safe_box_size/5.
#defined safe_interval/4.
#defined release_limit/6.
#defined release_limit_size/7.

% One value per parameter of a candidate state T.
value(O, S, T, x, X)     :- release_candidate(O, S, X, Y, Z, R, P, W), T = st(X, Y, Z, R, P, W).
value(O, S, T, y, Y)     :- release_candidate(O, S, X, Y, Z, R, P, W), T = st(X, Y, Z, R, P, W).
value(O, S, T, z, Z)     :- release_candidate(O, S, X, Y, Z, R, P, W), T = st(X, Y, Z, R, P, W).
value(O, S, T, roll, R)  :- release_candidate(O, S, X, Y, Z, R, P, W), T = st(X, Y, Z, R, P, W).
value(O, S, T, pitch, P) :- release_candidate(O, S, X, Y, Z, R, P, W), T = st(X, Y, Z, R, P, W).
value(O, S, T, yaw, W)   :- release_candidate(O, S, X, Y, Z, R, P, W), T = st(X, Y, Z, R, P, W).

% The region "all" and the per-size regions share one membership rule, keyed by Rg.
region_box(O, S, all, B) :- safe_box(_, O, S, B).
region_box(O, S, Sz, B)  :- safe_box_size(_, O, S, Sz, B).
region_limit(O, S, all, D, Lo, Hi) :- release_limit(_, O, S, D, Lo, Hi).
region_limit(O, S, Sz, D, Lo, Hi)  :- release_limit_size(_, O, S, Sz, D, Lo, Hi).

outside_limits(O, S, Rg, T) :- value(O, S, T, D, V), region_limit(O, S, Rg, D, Lo, Hi), V < Lo.
outside_limits(O, S, Rg, T) :- value(O, S, T, D, V), region_limit(O, S, Rg, D, Lo, Hi), V > Hi.

outside_box(O, S, T, B) :- value(O, S, T, D, V), region_box(O, S, _, B), safe_interval(B, D, Lo, Hi), V < Lo.
outside_box(O, S, T, B) :- value(O, S, T, D, V), region_box(O, S, _, B), safe_interval(B, D, Lo, Hi), V > Hi.

in_region(O, S, Rg, T) :- value(O, S, T, x, _), region_box(O, S, Rg, B), not outside_box(O, S, T, B),
                          not outside_limits(O, S, Rg, T).

safe_release(O, S, X, Y, Z, R, P, W) :- release_candidate(O, S, X, Y, Z, R, P, W),
                                        in_region(O, S, all, st(X, Y, Z, R, P, W)).
safe_release_size(O, S, Sz, X, Y, Z, R, P, W) :- release_candidate(O, S, X, Y, Z, R, P, W),
                                                 in_region(O, S, Sz, st(X, Y, Z, R, P, W)),
                                                 Sz != all.

#show safe_release/8.
#show safe_release_size/9.
