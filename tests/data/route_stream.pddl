(define (stream route)
  (:stream find-route
    :inputs (?a ?b)
    :domain (and (Place ?a) (Place ?b))
    :outputs (?r)
    :certified (Route ?a ?r ?b)))
