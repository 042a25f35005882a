; sbaes export of die_on_table: release_on(die, table), threshold 0.9
; from /tmp/gold/safe_region.json
; region 'all' over (x, y, z): 2 boxes, rounded inward to mm / mrad
; Units: metres and radians (SI); numbers are exact mm / mrad; negatives as (- 0 v).
(define (domain sbaes-die_on_table-classical)
  (:requirements :strips :typing)
  (:types graspable surface pose - object)
  (:predicates
    (held ?a - graspable)
    (above ?a - graspable ?b - surface)
    (safe-release ?a - graspable ?b - surface ?c - pose)
    (on ?a - graspable ?b - surface)
    (at_rest ?a - graspable)
    (released-at ?a - graspable ?b - pose)
  )

  ; release_on of die on table at a pose certified by (safe-release ?o ?s ?p)
  (:action release_on
    :parameters (?o - graspable ?s - surface ?p - pose)
    :precondition (and (held ?o)
         (above ?o ?s)
         (safe-release ?o ?s ?p))
    :effect (and (on ?o ?s)
         (at_rest ?o)
         (not (held ?o))
         (released-at ?o ?p)))
)
