(define (stream kitchen)
  (:stream sample-pose
    :inputs (?o ?r)
    :domain (Stackable ?o ?r)
    :outputs (?p)
    :certified (and (Pose ?o ?p) (Supported ?o ?p ?r)))
  (:stream sample-grasp
    :inputs (?o)
    :domain (Graspable ?o)
    :outputs (?g)
    :certified (Grasp ?o ?g))
  (:stream inverse-kinematics
    :inputs (?a ?o ?p ?g)
    :domain (and (Arm ?a) (Pose ?o ?p) (Grasp ?o ?g))
    :outputs (?q ?t)
    :certified (and (BConf ?q) (Traj ?t) (Kin ?a ?o ?p ?g ?q ?t)))
  (:stream plan-base-motion
    :fluents (AtPose)
    :inputs (?q1 ?q2)
    :domain (and (BConf ?q1) (BConf ?q2))
    :outputs (?t)
    :certified (and (Traj ?t) (BaseMotion ?q1 ?t ?q2)))
  (:stream test-cfree
    :inputs (?o ?p)
    :domain (Pose ?o ?p)
    :certified (CFree ?o ?p))
  (:function (MoveCost ?t) (and (Traj ?t)))
  (:predicate (TrajPoseCollision ?t ?o2 ?p2) (and (Traj ?t) (Pose ?o2 ?p2)))
  (:rule
    :inputs (?o ?p)
    :domain (and (Pose ?o ?p) (CFree ?o ?p))
    :certified (Safe ?o ?p))
)
