; Drop (release) a held object into an open container.
(define (operator drop_into)
  :parameters (?o - object ?c - container)
  :release (x y z roll pitch yaw)
  :precondition (and (held ?o) (above ?o ?c))
  :effect (and (inside ?o ?c) (at_rest ?o) (not (held ?o))))
