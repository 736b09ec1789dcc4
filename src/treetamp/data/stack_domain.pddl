; Stacks: boxes standing on boxes. An extension of the robot's domain (pick_domain.pddl)
; used when a scene has a stack or a goal (On A B) with B a box (tasks/robot.py). A box
; with another on it cannot be picked up (Clear); one standing on a box comes off it by
; `unstack` (the box below is clear again) and goes onto one by `stack` (no longer clear).
; Table placements stay with pick and place, so plain scenes plan exactly as before.
; (OnBox A B) is what a goal (On A B) with B a box becomes for the planner: a plain fluent,
; not the derived On, so K* keeps the LM-cut heuristic (any axiom rules it out).
(define (domain stack)
  (:predicates (Clear ?o) (Stacked ?o) (Stackable ?o ?s) (StackPose ?o ?p ?s) (OnBox ?o ?s))

  (:action pick
    :parameters (?o ?p ?g ?q ?a ?t)
    :precondition (and (AtPose ?o ?p) (HandEmpty) (AtBase ?q) (not (Released ?o))
                       (Clear ?o) (not (Stacked ?o))
                       (Kin ?o ?p ?g ?q ?a) (ArmMotion ?q ?a ?t))
    :effect (and (AtGrasp ?o ?g) (Holding ?o) (CanMove) (not (AtPose ?o ?p)) (not (HandEmpty))
                 (Taken ?p) (forall (?o2) (not (Released ?o2)))
                 (increase (total-cost) (ManipCost))))

  (:action unstack
    :parameters (?o ?p ?s ?g ?q ?a ?t)
    :precondition (and (AtPose ?o ?p) (HandEmpty) (AtBase ?q) (not (Released ?o))
                       (Clear ?o) (Stacked ?o) (StackPose ?o ?p ?s)
                       (Kin ?o ?p ?g ?q ?a) (ArmMotion ?q ?a ?t))
    :effect (and (AtGrasp ?o ?g) (Holding ?o) (CanMove) (not (AtPose ?o ?p)) (not (HandEmpty))
                 (not (Stacked ?o)) (Clear ?s) (not (OnBox ?o ?s))
                 (Taken ?p) (forall (?o2) (not (Released ?o2)))
                 (increase (total-cost) (ManipCost))))

  (:action stack
    :parameters (?o ?p ?s ?g ?q ?a ?t)
    :precondition (and (AtGrasp ?o ?g) (StackPose ?o ?p ?s) (Clear ?s) (AtBase ?q)
                       (not (Taken ?p)) (not (= ?o ?s))
                       (Kin ?o ?p ?g ?q ?a) (ArmMotion ?q ?a ?t))
    :effect (and (AtPose ?o ?p) (HandEmpty) (CanMove) (Released ?o) (not (AtGrasp ?o ?g))
                 (not (Holding ?o)) (Stacked ?o) (not (Clear ?s)) (OnBox ?o ?s)
                 (forall (?p2) (not (Taken ?p2)))
                 (increase (total-cost) (ManipCost))))
)
