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
%   inner_radius(Sz, R).  length(Sz, L).         the largest ball inside the object; its length
%   frame(F).  origin(A, O).                     the frame (world or target) and its origin
%   tan(A, T).                                   tangents (thousandths) for a container's tilts
%   pi(P).  half_pi(H).  upright_tolerance(T).
% Derived: limit(Sz, Parameter, Lo, Hi).

axis(x; y).
angle(roll; pitch; yaw).

% Which frame the parameters are in (sbaes.model.frame): frame(world), the
% centre of mass in world coordinates (the paper's), or frame(target): x, y
% relative to the target's origin(A, O), z the clearance of the object's
% lowest point above the origin.
world_frame :- frame(world).
target_frame :- frame(target).

% -- the world frame ---------------------------------------------------------
% Position: over the target, widened by a margin so that failures past the
% edge are sampled too.
span(Sz, A, Lo - M, Hi + M) :- world_frame, size(Sz), target(T), surface(T),
                               footprint(T, A, Lo, Hi), edge_margin(M).
span(Sz, A, Lo - M, Hi + M) :- world_frame, size(Sz), target(T), container(T), axis(A),
                               cavity(T, A, Lo, Hi), container_margin(M).

% Height of the centre: from touching the lowest point of the target with the
% object's bounding sphere (no orientation starts inside the target there) to
% the release clearance above its highest point; into a container the robot
% lowers the object, so at most the container clearance above the rim.
span(Sz, z, Lo + R + C1, Hi + R + C2) :- world_frame, target(T), surface(T),
                                         top_height(T, Lo, Hi),
                                         bounding_radius(Sz, R), clearance(C1, C2).
span(Sz, z, F + R + C1, Rim + R + C) :- world_frame, target(T), container(T),
                                        cavity(T, z, F, Rim), bounding_radius(Sz, R),
                                        clearance(C1, _), container_clearance(C).

% Within the robot's reach.
limit(Sz, A, Lo, Hi) :- world_frame, span(Sz, A, L, H), workspace(A, W1, W2),
                        Lo = #max { L; W1 }, Hi = #min { H; W2 }.

% -- the target frame --------------------------------------------------------
% Over a surface: its top face widened by the edge margin, relative to O.
span(Sz, A, Lo - M - O, Hi + M - O) :- target_frame, size(Sz), target(T), surface(T),
                                       footprint(T, A, Lo, Hi), edge_margin(M), origin(A, O).
% Into a container: within the opening, no nearer a wall than the object's
% inner radius (the largest ball inside it): nearer, every orientation starts
% inside the wall.
span(Sz, A, Lo + R - O, Hi - R - O) :- target_frame, target(T), container(T), axis(A),
                                       cavity(T, A, Lo, Hi), inner_radius(Sz, R), origin(A, O).

% Clearance: above a surface the robot's release clearance over the top's
% highest point (on a tilted top measured from the horizontal plane through O,
% so low releases over its low side are sampled too); into a container from
% its floor until the lowest point is the container clearance above the rim.
span(Sz, z, Lo - O + C1, Hi - O + C2) :- target_frame, size(Sz), target(T), surface(T),
                                         top_height(T, Lo, Hi), origin(z, O),
                                         clearance(C1, C2).
span(Sz, z, C1, Rim - F + C) :- target_frame, size(Sz), target(T), container(T),
                                cavity(T, z, F, Rim), clearance(C1, _), container_clearance(C).

% Within reach: the workspace bounds the centre, which is O + (x, y) and
% O_z + clearance + h with 0 <= h <= the bounding radius.
limit(Sz, A, Lo, Hi) :- target_frame, axis(A), span(Sz, A, L, H), workspace(A, W1, W2),
                        origin(A, O), Lo = #max { L; W1 - O }, Hi = #min { H; W2 - O }.
limit(Sz, z, Lo, Hi) :- target_frame, span(Sz, z, L, H), workspace(z, W1, W2), origin(z, O),
                        bounding_radius(Sz, R), Lo = #max { L; W1 - O }, Hi = #min { H; W2 - O - R }.

% Into a container, a tilt fits while the object, leaning from one edge of the
% floor to the opposite wall, is no more tilted: tan(tilt) <= (W - 2 r) / H
% with W the narrower side of the opening, r the inner radius and H the part
% of the object's length that can be inside (at most the depth).  A release
% tilted more starts inside a wall once its lower end is in the container.
% Roll and pitch are sampled each within a limit, so each gets the tilt whose
% combination with an equal tilt about the other axis fits: tan / sqrt 2.
% tan(A, T): T thousandths at A mrad; 1414 / 1000 is sqrt 2.
opening(W) :- target(T), container(T), W = #min { H - L : cavity(T, A, L, H), axis(A) }.
depth(D) :- target(T), container(T), cavity(T, z, F, Rim), D = Rim - F.
inside_length(Sz, H) :- length(Sz, L), depth(D), H = #min { L; D }.
fits(Sz, A) :- target_frame, tan(A, T), inside_length(Sz, H), opening(W), inner_radius(Sz, R),
               T * H * 1414 <= (W - 2 * R) * 1000 * 1000.
fit_tilt(Sz, A) :- size(Sz), fits(Sz, _), A = #max { X : fits(Sz, X) }.

% Onto a surface, an object that must end standing tips over once released
% tilted past its tipping angle, where its centre of mass passes over the edge
% it stands on: tan(tilt) = r / l for a cylinder of radius r and half length l;
% again divided by sqrt 2 for roll and pitch together.
stands_within(Sz, A) :- tan(A, T), target(S), surface(S), symmetry(cylinder),
                        inner_radius(Sz, R), length(Sz, L), T * L * 1414 <= 2 * R * 1000 * 1000.
fit_tilt(Sz, A) :- size(Sz), target(S), surface(S), stands_within(Sz, _),
                   A = #max { X : stands_within(Sz, X) }.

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
                      should_stand, upright_tolerance(T), not fit_tilt(Sz, _).
limit(Sz, P, 0, A) :- size(Sz), tilt_angle(P), reduced(P), symmetry(cylinder),
                      should_stand, fit_tilt(Sz, A).
limit(Sz, yaw, 0, H) :- size(Sz), reduced(yaw), symmetry(cylinder), half_pi(H).

% Where the robot's reach, not the target, bounds a position (``sbaes limits`` says so).
reach_axis(x; y; z).
reach_cap(Sz, A, low)  :- reach_axis(A), span(Sz, A, L, _), limit(Sz, A, Lo, _), Lo > L.
reach_cap(Sz, A, high) :- reach_axis(A), span(Sz, A, _, H), limit(Sz, A, _, Hi), Hi < H.

#show limit/4.
#show reach_cap/3.
