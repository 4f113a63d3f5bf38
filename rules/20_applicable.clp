;;; APPLICABLE: Rule 1 [Applicable grasp forces] (section 5): "The grasp forces must lie in the
;;; intersection of the friction cones with the contact point plane."  The nested alpha/beta/gamma
;;; enumeration runs in Python; the candidates stay there, this fact only counts them.
(defmodule APPLICABLE (import MAIN ?ALL))

(defrule APPLICABLE::rule-1-applicable-grasp-forces
   (manipulation-force)
   (not (candidates))
   =>
   (bind ?r (py-enumerate-applicable))
   (assert (candidates (count (nth$ 1 ?r)) (outer (nth$ 2 ?r)) (outer-nonempty (nth$ 3 ?r))))
   (assert (note (rule rule-1-applicable-grasp-forces) (message (py-describe-applicable)))))

(defrule APPLICABLE::rule-1-no-applicable-grasp-force
   (candidates (count 0))
   =>
   (assert (verdict (status failure) (rule rule-1-applicable-grasp-forces)
                    (message "Rule 1 failed: no grasp force f_h = N lambda lies inside every truncated friction cone; the contacts cannot squeeze the object."))))
