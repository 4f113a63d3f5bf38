;;; BACKWARD: mapping backward into object force space, lambda_opt = N* f_h,opt (section 5, last algorithm).
(defmodule BACKWARD (import MAIN ?ALL))

(defrule BACKWARD::map-backward-into-object-space
   (optimum (search ?s))
   (not (internal-force))
   =>
   (assert (internal-force (lambda (py-map-backward ?s))))
   (assert (note (rule map-backward-into-object-space) (message (py-describe-backward ?s)))))
