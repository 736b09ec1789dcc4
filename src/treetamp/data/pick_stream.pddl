; Streams for the pick domain (DESIGN §6). Decision streams: sample-grasp-direction
; (discrete, five sides) and sample-base-position (continuous, a seed in [0,1]^3).
(define (stream pick)
  (:stream sample-grasp-direction
    :inputs (?o)
    :domain (Graspable ?o)
    :outputs (?d)
    :certified (GraspDir ?o ?d))
  (:stream sample-grasp
    :inputs (?o ?d)
    :domain (GraspDir ?o ?d)
    :outputs (?g)
    :certified (Grasp ?o ?d ?g))
  (:stream sample-place-pose
    :inputs (?o ?s)
    :domain (Placeable ?o ?s)
    :outputs (?p)
    :certified (and (Pose ?o ?p) (PlacePose ?o ?p) (Supported ?o ?p ?s)))
  (:stream sample-base-position
    :inputs (?o ?p ?d ?g)
    :domain (and (Pose ?o ?p) (Grasp ?o ?d ?g))
    :outputs (?q)
    :certified (and (BaseConf ?q) (Reach ?o ?p ?g ?q)))
  (:stream plan-free-motion
    :inputs (?q1 ?q2)
    :domain (and (BaseConf ?q1) (BaseConf ?q2))
    :outputs (?t)
    :certified (BaseMotion ?q1 ?t ?q2))
  (:stream inverse-kinematics
    :inputs (?o ?p ?g ?q)
    :domain (Reach ?o ?p ?g ?q)
    :fluents (AtPose AtGrasp)
    :outputs (?a)
    :certified (Kin ?o ?p ?g ?q ?a))
  (:stream move-free-arm
    :inputs (?o ?p ?g ?q ?a)
    :domain (Kin ?o ?p ?g ?q ?a)
    :fluents (AtPose AtGrasp)
    :outputs (?t)
    :certified (ArmMotion ?q ?a ?t))
  (:function (Dist ?q1 ?q2) (and (BaseConf ?q1) (BaseConf ?q2)))
)
