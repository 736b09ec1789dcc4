; Put back: a goal (AtPose B p-B) wants B where it started, after moving it out of the way.
; An extension of the robot's domain (pick_domain.pddl) used when a goal says so
; (tasks/robot.py). Setting a box down gets its own joints and arm motion (PlaceKin,
; PlaceMotion), made by streams run with the box in the hand; picking keeps Kin and
; ArmMotion. With one fact for both, and one optimistic placeholder per stream instance,
; every plan that puts a box back set it down with the motion of its first pick there
; (planned from the tucked arm, the hand empty) and picked it up from where it was set
; aside with the motion that set it down: the runner refused each as stale-motion, so no
; plan with a put-back could succeed.
(define (domain putback)
  (:predicates (PlaceKin ?o ?p ?g ?q ?a) (PlaceMotion ?q ?a ?t))

  (:action place
    :parameters (?o ?p ?g ?q ?a ?t)
    :precondition (and (AtGrasp ?o ?g) (PlacePose ?o ?p) (AtBase ?q) (not (Taken ?p))
                       (PlaceKin ?o ?p ?g ?q ?a) (PlaceMotion ?q ?a ?t))
    :effect (and (AtPose ?o ?p) (HandEmpty) (CanMove) (Released ?o) (not (AtGrasp ?o ?g)) (not (Holding ?o))
                 (forall (?p2) (not (Taken ?p2)))
                 (increase (total-cost) (ManipCost))))
)
