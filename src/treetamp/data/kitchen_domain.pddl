; The kitchen task (after PDDLStream's kuka example): clean a box in a sink region, then
; cook it on a stove region. An extension of the robot's domain (pick_domain.pddl): it
; uses the robot's AtPose and Supported, and adds two actions that move nothing.
; The preconditions name the pose the box stands at rather than the derived (On ?o ?s), so
; a plan that needs no On goal keeps the LM-cut heuristic (axioms rule it out).
(define (domain kitchen)
  (:predicates (Sink ?s) (Stove ?s) (Cleaned ?o) (Cooked ?o))

  (:action clean
    :parameters (?o ?p ?s)
    :precondition (and (Sink ?s) (AtPose ?o ?p) (Supported ?o ?p ?s) (not (Cleaned ?o)))
    :effect (and (Cleaned ?o) (increase (total-cost) (ManipCost))))

  (:action cook
    :parameters (?o ?p ?s)
    :precondition (and (Stove ?s) (Cleaned ?o) (AtPose ?o ?p) (Supported ?o ?p ?s) (not (Cooked ?o)))
    :effect (and (Cooked ?o) (increase (total-cost) (ManipCost))))
)
