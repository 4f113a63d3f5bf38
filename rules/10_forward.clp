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

;;; Equilibrium G f + w_ext = 0: the grasp force N lambda never changes G f (G N = 0), so f_p = G* (-w_ext)
;;; decides it.  Psi and Omega never see a wrench outside range(G): without this check a plan could report
;;; contact forces that do not hold the object.
(defrule FORWARD::equilibrium-of-every-manipulation-force
   (manipulation-force)
   (not (equilibrium))
   =>
   (bind ?r (py-equilibrium))
   (assert (equilibrium (status (nth$ 1 ?r)) (vertex (nth$ 2 ?r)) (message (nth$ 3 ?r)))))

(defrule FORWARD::equilibrium-fails
   (equilibrium (status unbalanced) (message ?m))
   =>
   (assert (verdict (status failure) (rule equilibrium) (message ?m))))
