;;; FORWARD: mapping forward into contact force space, f_p^k = G* (-w_ext^k) (section 5, last algorithm).
(defmodule FORWARD (import MAIN ?ALL))

(defrule FORWARD::map-forward-into-contact-space
   (goal (name optimal-internal-force))
   (not (manipulation-force))
   =>
   (bind ?n (py-map-forward))
   (loop-for-count (?k 0 (- ?n 1))
      (assert (manipulation-force (vertex ?k) (first (py-vertex-first ?k))
                                  (multiplicity (py-vertex-multiplicity ?k)) (wrench (py-vertex-wrench ?k)))))
   (assert (note (rule map-forward-into-contact-space) (message (py-describe-forward)))))
