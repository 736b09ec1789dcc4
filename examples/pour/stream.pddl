; The pour pose of jug ?a over cup ?b: certifies (Pose ?a ?p), which is all the robot's
; sample-base-position needs to put a base in reach of it.
(define (stream pour)
  (:stream sample-pour-pose
    :inputs (?a ?b)
    :domain (Pourable ?a ?b)
    :outputs (?p)
    :certified (and (Pose ?a ?p) (PourPose ?a ?b ?p))))
