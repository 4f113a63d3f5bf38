;;; INTERVAL: the interval search [Optimal grasp force with respect to MA] (section 5).
;;; "lower bound: psi_min = 0, upper bound: psi_max < mu_t f_max for stability interval I_psi := [psi_min,
;;; psi_max] with psi_max := psi(f_h,best) and f_h,best = Most stable grasp force wrt. MA [G, N, MA, w0 = 0]".
;;; Bisection with the most secure grasp force (Rule 5): success at psi0 lowers psi_max to psi0 and keeps
;;; that force as f_h,opt, failure raises psi_min to psi0; "UNTIL psi_max - psi_min < eps0".
;;; Readings (settings facts):
;;;   psi-max min-over-vertices: psi(f_h,best) read as min_k Psi(f_p^k + f_h,best), the stability the most
;;;     stable force keeps over the area; grasp-force-alone: Psi(f_h,best) of the grasp force by itself.
;;;   interval-when-unstable: what "fails" means in section 7 ("Because this step fails ..., an interval
;;;     search ... is performed over the stability interval [0, 1100]").  TRUE: Success = FALSE, and the
;;;     interval search runs anyway; FALSE: the step was only unsatisfactory, the section 5 algorithm
;;;     (no interval search without Success) applies.
(defmodule INTERVAL (import MAIN ?ALL))

(defrule INTERVAL::interval-from-most-stable-grasp-force
   (search (id ?s) (purpose most-stable) (status ranged))
   (range-result (search ?s) (status success) (psi ?p))
   (setting (name psi-max) (value min-over-vertices))
   (not (interval))
   =>
   (assert (interval (lo 0.0) (hi ?p) (initial-hi ?p) (best ?s)))
   (assert (note (rule interval-from-most-stable-grasp-force)
                 (message (py-describe-interval-start ?s ?p most-stable-over-area)))))

(defrule INTERVAL::interval-from-most-stable-grasp-force-alone
   (search (id ?s) (purpose most-stable) (status ranged))
   (range-result (search ?s) (status success))
   (setting (name psi-max) (value grasp-force-alone))
   (not (interval))
   =>
   (bind ?p (py-psi-of-grasp-force ?s))
   (assert (interval (lo 0.0) (hi ?p) (initial-hi ?p) (best ?s)))
   (assert (note (rule interval-from-most-stable-grasp-force)
                 (message (py-describe-interval-start ?s ?p grasp-force-alone)))))

;;; Section 7 reading with psi-max min-over-vertices: the failed most stable force keeps Psi = 0 somewhere,
;;; so psi_max = min_k max_c Psi[c, k], the best single-vertex stability (our bound: no common grasp force
;;; can be more stable; it does not look at omega0).
(defrule INTERVAL::interval-when-most-stable-fails
   (search (id ?s) (purpose most-stable) (status ranged))
   (range-result (search ?s) (status failure) (formed TRUE))
   (setting (name interval-when-unstable) (value TRUE))
   (setting (name psi-max) (value min-over-vertices))
   (not (interval))
   =>
   (bind ?hi (py-best-single-stability))
   (assert (interval (lo 0.0) (hi ?hi) (initial-hi ?hi) (best 0)))
   (assert (note (rule interval-when-most-stable-fails)
                 (message (py-describe-interval-start ?s ?hi best-single-stability)))))

(defrule INTERVAL::interval-when-most-stable-fails-grasp-force-alone
   (search (id ?s) (purpose most-stable) (status ranged))
   (range-result (search ?s) (status failure) (formed TRUE))
   (setting (name interval-when-unstable) (value TRUE))
   (setting (name psi-max) (value grasp-force-alone))
   (not (interval))
   =>
   (bind ?hi (py-psi-of-grasp-force ?s))
   (assert (interval (lo 0.0) (hi ?hi) (initial-hi ?hi) (best 0)))
   (assert (note (rule interval-when-most-stable-fails)
                 (message (py-describe-interval-start ?s ?hi grasp-force-alone-failed)))))

(defrule INTERVAL::rule-4-no-stable-grip
   (search (id ?s) (purpose most-stable) (status ranged))
   (range-result (search ?s) (status failure) (formed TRUE) (message ?m))
   (setting (name interval-when-unstable) (value FALSE))
   =>
   (assert (verdict (status failure) (rule rule-4-most-stable-grasp-force)
                    (message (str-cat "Rule 4 failed (section 5 reading: no interval search without a stable grip): " ?m)))))

;;; Rule 2 failed for a vertex: no applicable grasp force is stable there, so psi_max = 0 and no common
;;; grasp force exists either; the interval search would have nothing to search.
(defrule INTERVAL::rule-2-no-single-compensating-grasp-force
   (search (id ?s) (purpose most-stable) (status ranged))
   (range-result (search ?s) (formed FALSE) (message ?m))
   (not (interval))
   =>
   (assert (verdict (status failure) (rule rule-2-single-compensating-grasp-force)
                    (message (str-cat "the grasp cannot hold the task force area. " ?m)))))

;;; Rule 5 [Grasp forces for secure grips]: one bisection step, the most secure grasp force at psi0.  It
;;; runs while the interval is wider than eps0, its midpoint is a float strictly inside it, and fewer than
;;; max-bisection-steps steps were taken.
(defrule INTERVAL::rule-5-most-secure-grasp-force
   (interval (lo ?lo) (hi ?hi) (steps ?n) (status searching))
   (setting (name eps0) (value ?e&:(>= (- ?hi ?lo) ?e)))
   (setting (name max-bisection-steps) (value ?cap&:(< ?n ?cap)))
   (test (< ?lo (/ (+ ?lo ?hi) 2.0) ?hi))
   (not (search (purpose bisection) (status ~used)))
   =>
   (bind ?psi0 (/ (+ ?lo ?hi) 2.0))
   (bind ?id (py-single-search security ?psi0))
   (assert (search (id ?id) (kind security) (purpose bisection) (threshold ?psi0) (status searched)))
   (focus COMPENSATION))

(defrule INTERVAL::interval-lower-psi-max-on-success
   ?i <- (interval (steps ?n) (status searching))
   ?f <- (search (id ?s) (purpose bisection) (threshold ?t) (status ranged))
   (range-result (search ?s) (status success))
   =>
   (modify ?f (status used))
   (modify ?i (hi ?t) (best ?s) (steps (+ ?n 1))))

(defrule INTERVAL::interval-raise-psi-min-on-failure
   ?i <- (interval (steps ?n) (status searching))
   ?f <- (search (id ?s) (purpose bisection) (threshold ?t) (status ranged))
   (range-result (search ?s) (status failure))
   =>
   (modify ?f (status used))
   (modify ?i (lo ?t) (steps (+ ?n 1))))

;;; The three ways the bisection ends: the desired accuracy, the float resolution (the midpoint of the
;;; interval is one of its ends: eps0 is below the float spacing there), the step cap.
(defrule INTERVAL::interval-converged
   ?i <- (interval (lo ?lo) (hi ?hi) (status searching))
   (setting (name eps0) (value ?e&:(< (- ?hi ?lo) ?e)))
   (not (search (purpose bisection) (status ~used)))
   =>
   (modify ?i (status converged) (stop accuracy)))

(defrule INTERVAL::interval-at-float-resolution
   ?i <- (interval (lo ?lo) (hi ?hi) (status searching))
   (setting (name eps0) (value ?e&:(>= (- ?hi ?lo) ?e)))
   (test (not (< ?lo (/ (+ ?lo ?hi) 2.0) ?hi)))
   (not (search (purpose bisection) (status ~used)))
   =>
   (modify ?i (status converged) (stop float-resolution)))

(defrule INTERVAL::interval-step-cap
   ?i <- (interval (steps ?n) (status searching))
   (setting (name max-bisection-steps) (value ?cap&:(>= ?n ?cap)))
   (not (search (purpose bisection) (status ~used)))
   =>
   (modify ?i (status converged) (stop step-cap)))

(defrule INTERVAL::interval-search-ended
   (interval (lo ?lo) (hi ?hi) (best ?b) (stop ?why) (status converged))
   (search (id ?m) (purpose most-stable))
   =>
   (assert (note (rule interval-converged) (message (py-describe-interval-end ?lo ?hi ?b ?why))))
   (if (> ?b 0)
    then (assert (optimum (search ?b)))
    else (assert (verdict (status failure) (rule rule-5-most-secure-grasp-force)
                          (message (py-describe-no-optimum ?m))))))
