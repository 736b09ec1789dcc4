; The put-back extension's streams: the same IK and arm motion as the robot's
; (inverse-kinematics, move-free-arm; streams/pick_map.py), as instances of their own for
; setting a box down, run where the box is in the hand.
(define (stream putback)
  (:stream inverse-kinematics-place
    :inputs (?o ?p ?g ?q)
    :domain (and (Reach ?o ?p ?g ?q) (PlacePose ?o ?p))
    :fluents (AtPose AtGrasp)
    :outputs (?a)
    :certified (PlaceKin ?o ?p ?g ?q ?a))
  (:stream move-holding-arm
    :inputs (?o ?p ?g ?q ?a)
    :domain (PlaceKin ?o ?p ?g ?q ?a)
    :fluents (AtPose AtGrasp)
    :outputs (?t)
    :certified (PlaceMotion ?q ?a ?t)))
