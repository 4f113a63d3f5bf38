;;; SECURITY: Rule 5 [Grasp forces for secure grips] (section 5): "The grasp forces must have a certain
;;; security factor relating to tolerances of the force areas."  The security search with minimum
;;; stability psi0 for every vertex (Rule 2); the interval search (INTERVAL) sets psi0.
(defmodule SECURITY (import MAIN ?ALL))

;;; Rule 2 [Single compensating grasp force], algorithm: security search with minimum stability.
(defrule SECURITY::rule-2-security-search-with-minimum-stability
   (search (id ?s) (kind security) (status searched))
   (manipulation-force (vertex ?k))
   (not (compensation (search ?s) (vertex ?k)))
   =>
   (bind ?r (py-compensation ?s ?k))
   (assert (compensation (search ?s) (vertex ?k) (status (nth$ 1 ?r)) (value (nth$ 2 ?r)))))

(defrule SECURITY::security-search-complete
   ?f <- (search (id ?s) (kind security) (status searched))
   (not (and (manipulation-force (vertex ?k)) (not (compensation (search ?s) (vertex ?k)))))
   =>
   (modify ?f (status compensated))
   (focus RANGE))
