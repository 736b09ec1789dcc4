; Mobile-manipulator pick (and place) domain, after table II of "Deep object-centered
; Heuristic for Robot Planning". Untyped, in PDDLStream's style: the stream file
; certifies the static facts (GraspDir, Grasp, Reach, BaseMotion, Kin, ArmMotion).
(define (domain pick)
  (:requirements :strips :equality :negative-preconditions :derived-predicates :universal-preconditions
                 :existential-preconditions :action-costs)
  (:predicates
    (Graspable ?o) (Surface ?s) (Placeable ?o ?s)
    (Pose ?o ?p) (PlacePose ?o ?p) (Supported ?o ?p ?s) (AtPose ?o ?p)
    (GraspDir ?o ?d) (Grasp ?o ?d ?g)
    (BaseConf ?q) (AtBase ?q) (Reach ?o ?p ?g ?q)
    (BaseMotion ?q1 ?t ?q2)
    (Kin ?o ?p ?g ?q ?a) (ArmMotion ?q ?a ?t)
    (HandEmpty) (AtGrasp ?o ?g) (Holding ?o) (CanMove) (On ?o ?s) (Released ?o) (Taken ?p))
  (:functions (Dist ?q1 ?q2) (ManipCost))

  ; A box is on a surface (a table or a region) when it stands at a pose supported there.
  (:derived (On ?o ?s) (exists (?p) (and (Supported ?o ?p ?s) (AtPose ?o ?p))))

  ; CanMove forbids two base motions in a row, so skeletons never drive there and back.
  (:action move-free-base
    :parameters (?q1 ?q2 ?t)
    :precondition (and (AtBase ?q1) (BaseMotion ?q1 ?t ?q2) (CanMove) (not (= ?q1 ?q2)))
    :effect (and (AtBase ?q2) (not (AtBase ?q1)) (not (CanMove))
                 (increase (total-cost) (Dist ?q1 ?q2))))

  (:action pick
    :parameters (?o ?p ?g ?q ?a ?t)
    :precondition (and (AtPose ?o ?p) (HandEmpty) (AtBase ?q) (not (Released ?o))
                       (Kin ?o ?p ?g ?q ?a) (ArmMotion ?q ?a ?t))
    :effect (and (AtGrasp ?o ?g) (Holding ?o) (CanMove) (not (AtPose ?o ?p)) (not (HandEmpty))
                 (Taken ?p) (forall (?o2) (not (Released ?o2)))
                 (increase (total-cost) (ManipCost))))

  ; Only sampled placements (and a box's initial pose when a goal wants it back there).
  ; Two guards keep K*'s answers free of loops that only shuffle a box: no picking a box up
  ; again where it was just set down (Released), no setting it down where it was just
  ; picked up (Taken), with nothing else done in between. pick clears Released, place
  ; clears Taken, and every action a task adds clears both (tasks/robot.py), so a box
  ; cleaned in a sink is picked up again from there.
  (:action place
    :parameters (?o ?p ?g ?q ?a ?t)
    :precondition (and (AtGrasp ?o ?g) (PlacePose ?o ?p) (AtBase ?q) (not (Taken ?p))
                       (Kin ?o ?p ?g ?q ?a) (ArmMotion ?q ?a ?t))
    :effect (and (AtPose ?o ?p) (HandEmpty) (CanMove) (Released ?o) (not (AtGrasp ?o ?g)) (not (Holding ?o))
                 (forall (?p2) (not (Taken ?p2)))
                 (increase (total-cost) (ManipCost))))

)
