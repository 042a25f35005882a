; Place (release) a held object on a support surface.
(define (operator release_on)
  :parameters (?o - object ?s - surface)
  :release (x y z roll pitch yaw)
  :precondition (and (held ?o) (above ?o ?s))
  :effect (and (on ?o ?s) (at_rest ?o) (not (held ?o))))
