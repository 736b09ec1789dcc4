(define (stream blocks2d)
  (:stream sample-pose                 ; a generator: a continuous decision
    :inputs (?b ?r)
    :domain (and (Block ?b) (Region ?r))
    :outputs (?p)
    :certified (and (Pose ?b ?p) (Contained ?b ?p ?r)))
  (:stream inside                      ; a test: is a pose inside a region
    :inputs (?b ?p ?r)
    :domain (and (Pose ?b ?p) (Region ?r))
    :certified (Contained ?b ?p ?r))
  (:stream grasp-conf                  ; a function: where the gripper stands to hold it
    :inputs (?b ?p)
    :domain (Pose ?b ?p)
    :outputs (?q)
    :certified (and (Conf ?q) (Kin ?b ?p ?q)))
  (:stream plan-motion                 ; a function with fluents: the carried block must clear the others
    :inputs (?q1 ?q2)
    :domain (and (Conf ?q1) (Conf ?q2))
    :fluents (AtPose Holding)
    :outputs (?t)
    :certified (Motion ?q1 ?t ?q2))
  (:stream cfree                       ; a test on two blocks' poses
    :inputs (?b ?p ?b2 ?p2)
    :domain (and (Pose ?b ?p) (Pose ?b2 ?p2))
    :certified (CFree ?b ?p ?b2 ?p2))
  (:function (Distance ?q1 ?q2) (and (Conf ?q1) (Conf ?q2)))
)
