; The stack extension's stream: a pose for box ?o on the top face of box ?s, where ?s
; stands now (a continuous decision: a quarter turn about the box below's axis).
(define (stream stack)
  (:stream sample-stack-pose
    :inputs (?o ?s)
    :domain (Stackable ?o ?s)
    :outputs (?p)
    :certified (and (Pose ?o ?p) (StackPose ?o ?p ?s) (Supported ?o ?p ?s))))
