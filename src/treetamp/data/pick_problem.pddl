; Two boxes on one table; hold box1. The scene files of world/ produce problems like this.
(define (problem pick-two-boxes)
  (:domain pick)
  (:objects box1 box2 p-box1 p-box2 table1 q0)
  (:init
    (Graspable box1) (Graspable box2) (Surface table1)
    (Placeable box1 table1) (Placeable box2 table1)
    (Pose box1 p-box1) (AtPose box1 p-box1) (Supported box1 p-box1 table1)
    (Pose box2 p-box2) (AtPose box2 p-box2) (Supported box2 p-box2 table1)
    (BaseConf q0) (AtBase q0) (HandEmpty) (CanMove)
    (= (ManipCost) 1))
  (:goal (Holding box1))
  (:metric minimize (total-cost))
)
