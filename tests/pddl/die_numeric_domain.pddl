; sbaes export of die_on_table: release_on(die, table), threshold 0.9
; from /tmp/gold/safe_region.json
; region 'all' over (x, y, z): 2 boxes, rounded inward to mm / mrad
; Units: metres and radians (SI); numbers are exact mm / mrad; negatives as (- 0 v).
(define (domain sbaes-die_on_table-numeric)
  (:requirements :strips :typing :numeric-fluents :disjunctive-preconditions)
  (:types graspable surface - object)
  (:predicates
    (is-die ?a - graspable)
    (is-table ?a - surface)
    (held ?a - graspable)
    (above ?a - graspable ?b - surface)
    (on ?a - graspable ?b - surface)
    (at_rest ?a - graspable)
  )
  (:functions
    (rx ?o - graspable)
    (ry ?o - graspable)
    (rz ?o - graspable)
    (rroll ?o - graspable)
    (rpitch ?o - graspable)
    (ryaw ?o - graspable)
    (step-x)
    (min-x)
    (max-x)
    (step-y)
    (min-y)
    (max-y)
    (step-z)
    (min-z)
    (max-z)
    (step-roll)
    (min-roll)
    (max-roll)
    (step-pitch)
    (min-pitch)
    (max-pitch)
    (step-yaw)
    (min-yaw)
    (max-yaw)
  )

  ; release_on of die on table: limits, then the safe region (union)
  (:action release_on
    :parameters (?o - graspable ?s - surface)
    :precondition (and (is-die ?o)
         (is-table ?s)
         (held ?o)
         (above ?o ?s)
         (>= (rx ?o) (- 0 0.4))
         (<= (rx ?o) 0.4)
         (>= (ry ?o) (- 0 0.4))
         (<= (ry ?o) 0.4)
         (>= (rz ?o) 0)
         (<= (rz ?o) 0.3)
         (>= (rroll ?o) (- 0 3.142))
         (<= (rroll ?o) 3.142)
         (>= (rpitch ?o) (- 0 3.142))
         (<= (rpitch ?o) 3.142)
         (>= (ryaw ?o) (- 0 3.142))
         (<= (ryaw ?o) 3.142)
         (or (and (>= (rx ?o) (- 0 0.2)) (<= (rx ?o) 0.2) (>= (ry ?o) (- 0 0.2)) (<= (ry ?o) 0.2) (>= (rz ?o) 0.005) (<= (rz ?o) 0.05))
             (and (>= (rx ?o) 0.2) (<= (rx ?o) 0.24) (>= (ry ?o) (- 0 0.1)) (<= (ry ?o) 0.1) (>= (rz ?o) 0.005) (<= (rz ?o) 0.04))))
    :effect (and (on ?o ?s)
         (at_rest ?o)
         (not (held ?o))))

  (:action shift-up-x
    :parameters (?o - graspable)
    :precondition (and (held ?o)
         (<= (+ (rx ?o) (step-x)) (max-x)))
    :effect (increase (rx ?o) (step-x)))

  (:action shift-down-x
    :parameters (?o - graspable)
    :precondition (and (held ?o)
         (>= (- (rx ?o) (step-x)) (min-x)))
    :effect (decrease (rx ?o) (step-x)))

  (:action shift-up-y
    :parameters (?o - graspable)
    :precondition (and (held ?o)
         (<= (+ (ry ?o) (step-y)) (max-y)))
    :effect (increase (ry ?o) (step-y)))

  (:action shift-down-y
    :parameters (?o - graspable)
    :precondition (and (held ?o)
         (>= (- (ry ?o) (step-y)) (min-y)))
    :effect (decrease (ry ?o) (step-y)))

  (:action shift-up-z
    :parameters (?o - graspable)
    :precondition (and (held ?o)
         (<= (+ (rz ?o) (step-z)) (max-z)))
    :effect (increase (rz ?o) (step-z)))

  (:action shift-down-z
    :parameters (?o - graspable)
    :precondition (and (held ?o)
         (>= (- (rz ?o) (step-z)) (min-z)))
    :effect (decrease (rz ?o) (step-z)))

  (:action shift-up-roll
    :parameters (?o - graspable)
    :precondition (and (held ?o)
         (<= (+ (rroll ?o) (step-roll)) (max-roll)))
    :effect (increase (rroll ?o) (step-roll)))

  (:action shift-down-roll
    :parameters (?o - graspable)
    :precondition (and (held ?o)
         (>= (- (rroll ?o) (step-roll)) (min-roll)))
    :effect (decrease (rroll ?o) (step-roll)))

  (:action shift-up-pitch
    :parameters (?o - graspable)
    :precondition (and (held ?o)
         (<= (+ (rpitch ?o) (step-pitch)) (max-pitch)))
    :effect (increase (rpitch ?o) (step-pitch)))

  (:action shift-down-pitch
    :parameters (?o - graspable)
    :precondition (and (held ?o)
         (>= (- (rpitch ?o) (step-pitch)) (min-pitch)))
    :effect (decrease (rpitch ?o) (step-pitch)))

  (:action shift-up-yaw
    :parameters (?o - graspable)
    :precondition (and (held ?o)
         (<= (+ (ryaw ?o) (step-yaw)) (max-yaw)))
    :effect (increase (ryaw ?o) (step-yaw)))

  (:action shift-down-yaw
    :parameters (?o - graspable)
    :precondition (and (held ?o)
         (>= (- (ryaw ?o) (step-yaw)) (min-yaw)))
    :effect (decrease (ryaw ?o) (step-yaw)))
)
