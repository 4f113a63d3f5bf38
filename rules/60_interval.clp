;;; INTERVAL: the interval search [Optimal grasp force with respect to MA] (section 5).
;;; I_psi = [0, psi_max] with psi_max = Psi of the most stable grasp force (omega0); bisection with the most
;;; secure grasp force (Rule 5): success at psi0 lowers psi_max to psi0 and keeps that force as f_h,opt,
;;; failure raises psi_min to psi0; until psi_max - psi_min < eps0.
;;; Reading of the paper: section 5 runs the bisection only when the most stable force succeeds; section 7
;;; runs it although that step "fails".  We follow section 7 when the setting interval-when-unstable is TRUE
;;; (the default), with psi_max = min over vertices of the best single-vertex stability (no common grasp
;;; force can be more stable), and section 5 when it is FALSE.
(defmodule INTERVAL (import MAIN ?ALL))

(defrule INTERVAL::interval-from-most-stable-grasp-force
   (search (id ?s) (purpose most-stable) (status ranged))
   (range-result (search ?s) (status success) (psi ?p))
   (not (interval))
   =>
   (assert (interval (lo 0.0) (hi ?p) (initial-hi ?p) (best ?s)))
   (assert (note (rule interval-from-most-stable-grasp-force) (message (py-describe-interval-start ?s 1)))))

(defrule INTERVAL::interval-when-most-stable-fails
   (search (id ?s) (purpose most-stable) (status ranged))
   (range-result (search ?s) (status failure))
   (not (compensation (search ?s) (status none)))
   (setting (name interval-when-unstable) (value TRUE))
   (not (interval))
   =>
   (bind ?hi (py-best-single-stability))
   (assert (interval (lo 0.0) (hi ?hi) (initial-hi ?hi) (best 0)))
   (assert (note (rule interval-when-most-stable-fails) (message (py-describe-interval-start ?s 0)))))

(defrule INTERVAL::rule-4-no-stable-grip
   (search (id ?s) (purpose most-stable) (status ranged))
   (range-result (search ?s) (status failure) (message ?m))
   (setting (name interval-when-unstable) (value FALSE))
   =>
   (assert (verdict (status failure) (rule rule-4-most-stable-grasp-force)
                    (message (str-cat "Rule 4 failed (section 5 reading: no interval search without a stable grip): " ?m)))))

;;; Rule 2 failed for a vertex: no applicable grasp force is stable there, so psi_max = 0 and no common
;;; grasp force exists either; the interval search would have nothing to search.
(defrule INTERVAL::rule-2-no-single-compensating-grasp-force
   (search (id ?s) (purpose most-stable) (status ranged))
   (range-result (search ?s) (status failure) (message ?m))
   (compensation (search ?s) (status none))
   (not (interval))
   =>
   (assert (verdict (status failure) (rule rule-2-single-compensating-grasp-force)
                    (message (str-cat "the grasp cannot hold the task force area. " ?m)))))

;;; Rule 5 [Grasp forces for secure grips]: one bisection step, the most secure grasp force at psi0.
(defrule INTERVAL::rule-5-most-secure-grasp-force
   (interval (lo ?lo) (hi ?hi) (status searching))
   (setting (name eps0) (value ?e&:(>= (- ?hi ?lo) ?e)))
   (not (search (purpose bisection) (status ~used)))
   =>
   (bind ?psi0 (/ (+ ?lo ?hi) 2.0))
   (bind ?id (py-single-search security ?psi0))
   (assert (search (id ?id) (kind security) (purpose bisection) (threshold ?psi0) (status searched)))
   (focus SECURITY))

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

(defrule INTERVAL::interval-converged
   ?i <- (interval (lo ?lo) (hi ?hi) (best ?b) (status searching))
   (setting (name eps0) (value ?e&:(< (- ?hi ?lo) ?e)))
   (not (search (purpose bisection) (status ~used)))
   =>
   (modify ?i (status converged))
   (assert (note (rule interval-converged) (message (py-describe-interval-end ?lo ?hi ?b))))
   (if (> ?b 0)
    then (assert (optimum (search ?b)))
    else (assert (verdict (status failure) (rule rule-5-most-secure-grasp-force)
                          (message (py-describe-no-optimum))))))
