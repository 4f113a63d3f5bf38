;;; STABILITY: Rule 4 [Grasp forces for stable grips] (section 5): "The grasp forces must have a certain
;;; stability factor relating to rolling and slipping motions."  The most stable grasp force w.r.t. the
;;; manipulation force area with minimum security omega0, built from Rule 2 per vertex (COMPENSATION)
;;; and Rule 3 (RANGE).  The search fact's purpose most-stable marks it for every later rule.
(defmodule STABILITY (import MAIN ?ALL))

(defrule STABILITY::rule-4-most-stable-grasp-force
   (candidates (count ?n&:(> ?n 0)))
   (setting (name omega0) (value ?w0))
   (not (search (purpose most-stable)))
   =>
   (bind ?id (py-single-search stability ?w0))
   (assert (search (id ?id) (kind stability) (purpose most-stable) (threshold ?w0) (status searched)))
   (focus COMPENSATION))
