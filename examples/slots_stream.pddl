(define (stream slots)
  (:stream free-slots                  ; a list function: a discrete decision over the slots
    :inputs (?i)
    :domain (Item ?i)
    :outputs (?s)
    :certified (Slot ?i ?s))
  (:stream apart                       ; a test: may two items stand in these slots
    :inputs (?i ?s ?i2 ?s2)
    :domain (and (Slot ?i ?s) (Slot ?i2 ?s2))
    :certified (Apart ?i ?s ?i2 ?s2))
)
