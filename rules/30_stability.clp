;;; STABILITY: Rule 4 [Grasp forces for stable grips] (section 5): "The grasp forces must have a certain
;;; stability factor relating to rolling and slipping motions."  The most stable grasp force w.r.t. the
;;; manipulation force area with minimum security omega0, built from Rule 2 per vertex.
(defmodule STABILITY (import MAIN ?ALL))

(defrule STABILITY::rule-4-most-stable-grasp-force
   (candidates (count ?n&:(> ?n 0)))
   (setting (name omega0) (value ?w0))
   (not (search (purpose most-stable)))
   =>
   (bind ?id (py-single-search stability ?w0))
   (assert (search (id ?id) (kind stability) (purpose most-stable) (threshold ?w0) (status searched))))

;;; Rule 2 [Single compensating grasp force]: "Each grasp force must compensate a corresponding
;;; manipulation force of a given force area."  Algorithm: stability search with minimum security.
(defrule STABILITY::rule-2-stability-search-with-minimum-security
   (search (id ?s) (kind stability) (status searched))
   (manipulation-force (vertex ?k))
   (not (compensation (search ?s) (vertex ?k)))
   =>
   (bind ?r (py-compensation ?s ?k))
   (assert (compensation (search ?s) (vertex ?k) (status (nth$ 1 ?r)) (value (nth$ 2 ?r)))))

(defrule STABILITY::stability-search-complete
   ?f <- (search (id ?s) (kind stability) (status searched))
   (not (and (manipulation-force (vertex ?k)) (not (compensation (search ?s) (vertex ?k)))))
   =>
   (modify ?f (status compensated))
   (focus RANGE))
