;;; RANGE: Rule 3 [Range compensating grasp force] (section 5): "A particular grasp force value must
;;; compensate all manipulation forces of a given force area."  f_h,best is the range force of the
;;; per-vertex answers, read by the setting range-force: "the mean value s of the range set HS" (mean) or,
;;; "fully equivalent, the center of gravity of the corresponding grasp force area HA" (hull-centroid).
;;; The success test is decided here, from Psi_min = min_k Psi(f_p^k + f_h,best); when Rule 2 already
;;; failed for a vertex no range force is formed and the result is a failure.
(defmodule RANGE (import MAIN ?ALL))

(defrule RANGE::rule-3-range-compensating-grasp-force
   (search (id ?s) (status compensated))
   (setting (name range-force) (value ?how))
   (not (range-result (search ?s)))
   =>
   (bind ?r (py-range-force ?s ?how))
   (assert (range-result (search ?s) (status open) (formed (nth$ 1 ?r)) (psi (nth$ 2 ?r)) (omega (nth$ 3 ?r))
                         (worst-vertex (nth$ 4 ?r)) (contact (nth$ 5 ?r)) (constraint (nth$ 6 ?r)))))

(defrule RANGE::rule-3-not-formed
   ?r <- (range-result (status open) (formed FALSE))
   =>
   (modify ?r (status failure)))

;;; [Most stable grasp force wrt. MA]: "IF for all k: Psi(f_p^k + f_h,best) > 0 THEN Success <- TRUE".
(defrule RANGE::rule-3-stable-at-every-vertex
   ?r <- (range-result (search ?s) (status open) (formed TRUE) (psi ?p))
   (search (id ?s) (kind stability))
   =>
   (modify ?r (status (if (> ?p 0.0) then success else failure))))

;;; [Most secure grasp force wrt. MA], as printed: "IF for all k: Psi(f_p^k + f_h,best) > psi0 THEN
;;; Success <- TRUE" (setting security-success printed).
(defrule RANGE::rule-3-secure-as-printed
   ?r <- (range-result (search ?s) (status open) (formed TRUE) (psi ?p))
   (search (id ?s) (kind security) (threshold ?t))
   (setting (name security-success) (value printed))
   =>
   (modify ?r (needed ?t) (status (if (> ?p ?t) then success else failure))))

;;; The other reading (setting security-success positive): the range force only has to hold every vertex,
;;; Psi(f_p^k + f_h,best) > 0; psi0 still bounds each per-vertex answer of Rule 2.
(defrule RANGE::rule-3-secure-if-positive
   ?r <- (range-result (search ?s) (status open) (formed TRUE) (psi ?p))
   (search (id ?s) (kind security))
   (setting (name security-success) (value positive))
   =>
   (modify ?r (status (if (> ?p 0.0) then success else failure))))

(defrule RANGE::rule-3-decided
   ?r <- (range-result (search ?s) (status ?st&success|failure) (needed ?t))
   ?f <- (search (id ?s) (status compensated))
   =>
   (bind ?m (py-describe-range ?s ?st ?t))
   (modify ?r (message ?m))
   (assert (note (rule rule-3-range-compensating-grasp-force) (search ?s) (message ?m)))
   (modify ?f (status ranged)))
