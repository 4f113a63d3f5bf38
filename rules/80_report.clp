;;; REPORT: the verdict of the general rule.  A failure verdict asserted by an earlier phase (or by a
;;; task's own rules) stands; otherwise an internal force means success.
(defmodule REPORT (import MAIN ?ALL))

(defrule REPORT::report-optimal-internal-force
   (internal-force)
   (optimum (search ?s))
   (not (verdict))
   =>
   (assert (verdict (status success) (rule general-rule-grasp-parameter-optimisation)
                    (message (py-describe-optimum ?s)))))

(defrule REPORT::report-no-answer
   (not (verdict))
   (not (internal-force))
   =>
   (assert (verdict (status failure) (rule general-rule-grasp-parameter-optimisation)
                    (message "no phase produced an internal force (see the notes above)"))))
