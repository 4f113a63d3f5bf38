;;; COMPENSATION: Rule 2 [Single compensating grasp force] (section 5): "Each grasp force must compensate a
;;; corresponding manipulation force of a given force area."  One rule for both of the paper's algorithms:
;;; the search's kind says which one the helper runs, "stability search with minimum security" (Rule 4's
;;; searches) or "security search with minimum stability" (Rule 5's).
(defmodule COMPENSATION (import MAIN ?ALL))

(defrule COMPENSATION::rule-2-single-compensating-grasp-force
   (search (id ?s) (status searched))
   (manipulation-force (vertex ?k))
   (not (compensation (search ?s) (vertex ?k)))
   =>
   (bind ?r (py-compensation ?s ?k))
   (assert (compensation (search ?s) (vertex ?k) (status (nth$ 1 ?r)) (value (nth$ 2 ?r)))))

(defrule COMPENSATION::compensation-complete
   ?f <- (search (id ?s) (status searched))
   (not (and (manipulation-force (vertex ?k)) (not (compensation (search ?s) (vertex ?k)))))
   =>
   (modify ?f (status compensated))
   (focus RANGE))
