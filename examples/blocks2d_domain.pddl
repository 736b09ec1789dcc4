; A suction gripper on a 1-D track above a table line moves blocks between regions.
; Written for treetamp's examples; place is refused where a block already stands.
(define (domain blocks2d)
  (:requirements :strips :equality :derived-predicates :negative-preconditions :action-costs)
  (:predicates
    (Block ?b) (Region ?r) (Conf ?q) (Pose ?b ?p) (Kin ?b ?p ?q) (Motion ?q1 ?t ?q2)
    (Contained ?b ?p ?r) (CFree ?b ?p ?b2 ?p2)
    (AtPose ?b ?p) (AtConf ?q) (Holding ?b) (HandEmpty) (CanMove)
    (In ?b ?r) (Occupied ?b ?p))
  (:functions (Distance ?q1 ?q2) (GraspCost))
  (:action move
    :parameters (?q1 ?t ?q2)
    :precondition (and (Motion ?q1 ?t ?q2) (AtConf ?q1) (CanMove))
    :effect (and (AtConf ?q2) (not (AtConf ?q1)) (not (CanMove))
                 (increase (total-cost) (Distance ?q1 ?q2))))
  (:action pick
    :parameters (?b ?p ?q)
    :precondition (and (Kin ?b ?p ?q) (AtConf ?q) (AtPose ?b ?p) (HandEmpty))
    :effect (and (Holding ?b) (CanMove) (not (AtPose ?b ?p)) (not (HandEmpty))
                 (increase (total-cost) (GraspCost))))
  (:action place
    :parameters (?b ?p ?q)
    :precondition (and (Kin ?b ?p ?q) (AtConf ?q) (Holding ?b) (not (Occupied ?b ?p)))
    :effect (and (AtPose ?b ?p) (HandEmpty) (CanMove) (not (Holding ?b))
                 (increase (total-cost) (GraspCost))))
  ; a pose is occupied when a block standing elsewhere overlaps it: CFree is a test stream
  (:derived (Occupied ?b ?p)
    (exists (?b2 ?p2) (and (Pose ?b ?p) (AtPose ?b2 ?p2) (not (CFree ?b ?p ?b2 ?p2)))))
  (:derived (In ?b ?r)
    (exists (?p) (and (Contained ?b ?p ?r) (AtPose ?b ?p))))
)
