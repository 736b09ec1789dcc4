; Items are packed into numbered slots of a shelf, one item per slot.
; Written for treetamp's examples; pack is refused where the slot conflicts with a packed item.
(define (domain slots)
  (:requirements :strips :derived-predicates :negative-preconditions :action-costs)
  (:predicates
    (Item ?i) (Slot ?i ?s) (Apart ?i ?s ?i2 ?s2)
    (Unpacked ?i) (InSlot ?i ?s) (Packed ?i) (Conflict ?i ?s))
  (:action pack
    :parameters (?i ?s)
    :precondition (and (Slot ?i ?s) (Unpacked ?i) (not (Conflict ?i ?s)))
    :effect (and (InSlot ?i ?s) (Packed ?i) (not (Unpacked ?i))
                 (increase (total-cost) 1)))
  ; a slot conflicts when an item already packed is not apart from it: Apart is a test stream
  (:derived (Conflict ?i ?s)
    (exists (?i2 ?s2) (and (Slot ?i ?s) (InSlot ?i2 ?s2) (not (Apart ?i ?s ?i2 ?s2)))))
)
