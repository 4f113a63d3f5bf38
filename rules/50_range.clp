;;; RANGE: Rule 3 [Range compensating grasp force] (section 5): "A particular grasp force value must
;;; compensate all manipulation forces of a given force area."  f_h,best = mean of the per-vertex answers;
;;; success only if Psi(f_p^k + f_h,best) exceeds the search's bound at every vertex k.
(defmodule RANGE (import MAIN ?ALL))

(defrule RANGE::rule-3-range-compensating-grasp-force
   ?f <- (search (id ?s) (status compensated))
   (not (compensation (search ?s) (status none)))
   =>
   (bind ?r (py-range-compensation ?s))
   (assert (range-result (search ?s) (status (nth$ 1 ?r)) (psi (nth$ 2 ?r)) (omega (nth$ 3 ?r))
                         (worst-vertex (nth$ 4 ?r)) (contact (nth$ 5 ?r)) (constraint (nth$ 6 ?r))
                         (message (nth$ 7 ?r))))
   (assert (note (rule rule-3-range-compensating-grasp-force) (message (nth$ 7 ?r))))
   (modify ?f (status ranged)))

;;; Rule 3 cannot hold when Rule 2 already failed for one vertex: no mean can be formed.
(defrule RANGE::rule-3-range-not-compensated
   ?f <- (search (id ?s) (status compensated))
   (compensation (search ?s) (vertex ?k) (status none))
   (not (compensation (search ?s) (vertex ?j&:(< ?j ?k)) (status none)))
   =>
   (bind ?r (py-range-compensation ?s))
   (assert (range-result (search ?s) (status failure) (psi 0.0) (omega 0.0) (worst-vertex (nth$ 4 ?r))
                         (contact (nth$ 5 ?r)) (constraint (nth$ 6 ?r)) (message (nth$ 7 ?r))))
   (assert (note (rule rule-3-range-not-compensated) (message (nth$ 7 ?r))))
   (modify ?f (status ranged)))
