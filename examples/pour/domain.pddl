; Pour: hold a box (a jug) over another (a cup). An extension of the robot's domain: it uses
; the robot's AtGrasp, AtBase, Kin and ArmMotion, so the robot's own streams (base position,
; IK, arm motion) reach the pour pose, a pose of the held box above the cup.
(define (domain pour)
  (:predicates (Pourable ?a ?b) (PourPose ?a ?b ?p) (Poured ?a ?b))
  (:action pour
    :parameters (?a ?b ?p ?g ?q ?c ?t)
    :precondition (and (AtGrasp ?a ?g) (PourPose ?a ?b ?p) (AtBase ?q)
                       (Kin ?a ?p ?g ?q ?c) (ArmMotion ?q ?c ?t) (not (Poured ?a ?b)))
    :effect (and (Poured ?a ?b) (CanMove) (increase (total-cost) (ManipCost))))
)
