; A kitchen domain in PDDLStream's example style (untyped, lax requirements), exercising
; derived predicates, function-term costs, constants, quantifiers and conditional effects.
(define (domain kitchen)
  (:requirements :strips :equality)
  (:constants @sink @stove)
  (:predicates
    (Arm ?a) (Stackable ?o ?r) (Sink ?r) (Stove ?r)
    (Grasp ?o ?g) (Kin ?a ?o ?p ?g ?q ?t) (BaseMotion ?q1 ?t ?q2)
    (Supported ?o ?p ?r) (TrajPoseCollision ?t ?o ?p)
    (AtPose ?o ?p) (AtGrasp ?a ?o ?g) (HandEmpty ?a) (AtBConf ?q) (CanMove)
    (Cleaned ?o) (Cooked ?o) (On ?o ?r) (Holding ?a ?o) (UnsafeBTraj ?t) (Dirty ?o))
  (:functions (MoveCost ?t) (PickCost))
  (:action move_base
    :parameters (?q1 ?q2 ?t)
    :precondition (and (BaseMotion ?q1 ?t ?q2) (AtBConf ?q1) (CanMove)
                       (not (= ?q1 ?q2)) (not (UnsafeBTraj ?t)))
    :effect (and (AtBConf ?q2) (not (AtBConf ?q1)) (not (CanMove))
                 (increase (total-cost) (MoveCost ?t))))
  (:action pick
    :parameters (?a ?o ?p ?g ?q ?t)
    :precondition (and (Kin ?a ?o ?p ?g ?q ?t) (AtPose ?o ?p) (HandEmpty ?a) (AtBConf ?q))
    :effect (and (AtGrasp ?a ?o ?g) (CanMove) (not (AtPose ?o ?p)) (not (HandEmpty ?a))
                 (increase (total-cost) (PickCost))))
  (:action clean
    :parameters (?o ?r)
    :precondition (and (Stackable ?o ?r) (Sink ?r) (On ?o ?r)
                       (or (Dirty ?o) (not (Cleaned ?o)))
                       (imply (Cooked ?o) (Dirty ?o)))
    :effect (and (Cleaned ?o) (when (Dirty ?o) (not (Dirty ?o))) (increase (total-cost) 1)))
  (:action wipe-all
    :parameters (?r)
    :precondition (and (Sink ?r) (forall (?o) (imply (On ?o ?r) (Cleaned ?o))))
    :effect (forall (?o) (when (On ?o ?r) (not (Dirty ?o)))))
  (:derived (On ?o ?r) (exists (?p) (and (Supported ?o ?p ?r) (AtPose ?o ?p))))
  (:derived (Holding ?a ?o) (exists (?g) (and (Arm ?a) (Grasp ?o ?g) (AtGrasp ?a ?o ?g))))
  (:derived (UnsafeBTraj ?t) (exists (?o2 ?p2) (and (TrajPoseCollision ?t ?o2 ?p2) (AtPose ?o2 ?p2))))
)
