;;; BACKWARD: mapping backward into object force space, lambda_opt = N* f_h,opt (section 5, last algorithm).
(defmodule BACKWARD (import MAIN ?ALL))

(defrule BACKWARD::map-backward-into-object-space
   (optimum (search ?s))
   (not (internal-force))
   =>
   (assert (internal-force (lambda (py-map-backward ?s))))
   (assert (note (rule map-backward-into-object-space) (message (py-describe-backward ?s)))))

;;; The joint torques tau = D f of the planned contact forces, at every vertex, against the hand's limits:
;;; Psi and Omega only see the friction cones, and a grip is only planned if the fingers can produce it.
(defrule BACKWARD::joint-torque-limits
   (optimum (search ?s))
   (internal-force)
   (not (torque-check))
   =>
   (bind ?r (py-torque-check ?s))
   (assert (torque-check (status (nth$ 1 ?r)) (message (nth$ 2 ?r))))
   (if (neq (nth$ 1 ?r) exceeded) then (assert (note (rule joint-torque-limits) (message (nth$ 2 ?r))))))

(defrule BACKWARD::joint-torque-limit-exceeded
   (torque-check (status exceeded) (message ?m))
   =>
   (assert (verdict (status failure) (rule joint-torque-limits) (message ?m))))
