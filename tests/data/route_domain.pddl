; Three places, a route stream between any two: from a, reach c. Exactly two loopless
; skeletons exist (a->c and a->b->c); everything else K* returns revisits a place.
(define (domain route)
  (:requirements :strips :typing :action-costs)
  (:types place - object route)
  (:predicates (At ?x - place) (Place ?x - place) (Route ?a - place ?r - route ?b - place))
  (:functions (total-cost) - number)
  (:action go
    :parameters (?a - place ?r - route ?b - place)
    :precondition (and (At ?a) (Route ?a ?r ?b))
    :effect (and (At ?b) (not (At ?a)) (increase (total-cost) 1))))
