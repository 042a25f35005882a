% SBAES step 2: the limits of the releasing state, per size category.
%
% Domain facts (sbaes.logic.limits; integers, mm and mrad):
%   size(Sz).  bounding_radius(Sz, R).           the object at each size category
%   target(T).  surface(T).  container(T).
%   footprint(T, A, Lo, Hi).                     a surface's top face, A in x, y
%   top_height(T, Lo, Hi).                       lowest and highest point of that face
%   cavity(T, A, Lo, Hi).                        a container's inner volume, A in x, y, z
%   workspace(A, Lo, Hi).  clearance(Lo, Hi).    the robot's reach and release heights
%   edge_margin(M).  container_margin(M).        how far limits reach past the target
%   container_clearance(C).                      how far above a container's rim releases start
%   symmetry(S).  reduce_symmetry.               the object's symmetry; the experiment asks to use it
%   example_angle(P, A).  orientation_tolerance(T).  the example's orientation, and how far the
%                                                robot's grasp may turn from it (if it holds the
%                                                object in a known pose, as on the inclined table)
%   released(O).  end(P).                        the example's end sentence (description.lp)
%   pi(P).  half_pi(H).  upright_tolerance(T).
% Derived: limit(Sz, Parameter, Lo, Hi).

axis(x; y).
angle(roll; pitch; yaw).

% Position: over the target, widened by a margin so that failures past the
% edge are sampled too.
span(Sz, A, Lo - M, Hi + M) :- size(Sz), target(T), surface(T),
                               footprint(T, A, Lo, Hi), edge_margin(M).
span(Sz, A, Lo - M, Hi + M) :- size(Sz), target(T), container(T), axis(A),
                               cavity(T, A, Lo, Hi), container_margin(M).

% Height of the centre: from touching the lowest point of the target with the
% object's bounding sphere (no orientation starts inside the target there) to
% the release clearance above its highest point; into a container the robot
% lowers the object, so at most the container clearance above the rim.
span(Sz, z, Lo + R + C1, Hi + R + C2) :- target(T), surface(T), top_height(T, Lo, Hi),
                                         bounding_radius(Sz, R), clearance(C1, C2).
span(Sz, z, F + R + C1, Rim + R + C) :- target(T), container(T), cavity(T, z, F, Rim),
                                        bounding_radius(Sz, R), clearance(C1, _),
                                        container_clearance(C).

% Within the robot's reach.
limit(Sz, A, Lo, Hi) :- span(Sz, A, L, H), workspace(A, W1, W2),
                        Lo = #max { L; W1 }, Hi = #min { H; W2 }.

% Orientation: around the example's when the grasp fixes it; else a full turn
% about each axis, unless the experiment asks for the paper's symmetry
% reduction (its experiment 3).
held_pose :- orientation_tolerance(_).
limit(Sz, P, A - T, A + T) :- size(Sz), example_angle(P, A), orientation_tolerance(T).
reduced(P) :- angle(P), reduce_symmetry, symmetry(S), S != none, not held_pose.
limit(Sz, P, -Pi, Pi) :- size(Sz), angle(P), pi(Pi), not reduced(P), not held_pose.

% A cube looks the same after a quarter turn about a face normal.
limit(Sz, P, 0, H) :- size(Sz), reduced(P), symmetry(cube), half_pi(H).
% A box with unequal sides after a half turn.
limit(Sz, P, 0, Pi) :- size(Sz), reduced(P), symmetry(box), pi(Pi).

% A cylinder: tilting beyond a quarter turn mirrors a smaller tilt; if the
% example ends with it standing, only tilts within the upright tolerance can
% end standing without help, so roll and pitch narrow to that.
tilt_angle(roll; pitch).
should_stand :- released(O), end(upright(O)).
limit(Sz, P, 0, H) :- size(Sz), tilt_angle(P), reduced(P), symmetry(cylinder),
                      not should_stand, half_pi(H).
limit(Sz, P, 0, T) :- size(Sz), tilt_angle(P), reduced(P), symmetry(cylinder),
                      should_stand, upright_tolerance(T).
limit(Sz, yaw, 0, H) :- size(Sz), reduced(yaw), symmetry(cylinder), half_pi(H).

#show limit/4.
