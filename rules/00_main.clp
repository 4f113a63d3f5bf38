;;; kdh_kb knowledge base, MAIN module: the shared fact types and the top-level control.
;;; Paper section 5: "General rule [Grasp parameter optimization]: the parameters must be chosen such that
;;; the contact point dependent grasp forces f_h in the contact space are optimal and the resulting grip
;;; is both stable and secure with respect to the specific task."
;;; Control is by goal facts and focus (one module per phase), not by salience.  Numbers live in Python
;;; (kdh_kb.planning.grasp_planning); facts refer to them by id.

(defmodule MAIN (export ?ALL))

(deftemplate MAIN::goal
   (slot name (type SYMBOL) (allowed-symbols optimal-internal-force))
   (slot status (type SYMBOL) (allowed-symbols open planned) (default open)))

(deftemplate MAIN::setting                     ; the task's planner section, one fact per key
   (slot name (type SYMBOL))
   (slot value))

(deftemplate MAIN::manipulation-force          ; f_p^k = G* (-w_ext^k) of a distinct force-area vertex
   (slot vertex (type INTEGER))                ; distinct-vertex index (0-based, as in Python)
   (slot first (type INTEGER))                 ; its first position in force_area.vertices
   (slot multiplicity (type INTEGER))
   (multislot wrench (type NUMBER)))

(deftemplate MAIN::equilibrium                 ; can G f + w_ext = 0 hold at every vertex (w_ext in range G)?
   (slot status (type SYMBOL) (allowed-symbols balanced unbalanced))
   (slot vertex (type INTEGER))                ; first unbalanced position in force_area.vertices (-1: none)
   (slot message (type STRING)))

(deftemplate MAIN::candidates                  ; Rule 1: the applicable grasp forces (array in Python)
   (slot count (type INTEGER))
   (slot outer (type INTEGER))
   (slot outer-nonempty (type INTEGER)))

(deftemplate MAIN::search                      ; one search over the manipulation force area
   (slot id (type INTEGER))
   (slot kind (type SYMBOL) (allowed-symbols stability security))
   (slot purpose (type SYMBOL) (allowed-symbols most-stable bisection))
   (slot threshold (type NUMBER))              ; omega0 (stability search) or psi0 (security search)
   (slot status (type SYMBOL) (allowed-symbols searched compensated ranged used)))

(deftemplate MAIN::compensation                ; Rule 2: a single compensating grasp force for one vertex
   (slot search (type INTEGER))
   (slot vertex (type INTEGER))
   (slot status (type SYMBOL) (allowed-symbols found none))
   (slot value (type NUMBER)))                 ; the Psi (stability) or Omega (security) it reached

(deftemplate MAIN::range-result                ; Rule 3: one grasp force for the whole force area
   (slot search (type INTEGER))
   (slot status (type SYMBOL) (allowed-symbols open success failure))   ; open: the success test is pending
   (slot formed (type SYMBOL) (allowed-symbols TRUE FALSE))            ; FALSE: Rule 2 failed at a vertex
   (slot psi (type NUMBER))
   (slot needed (type NUMBER) (default 0.0))   ; the bound the success test held psi against
   (slot omega (type NUMBER))
   (slot worst-vertex (type INTEGER))
   (slot contact (type STRING))
   (slot constraint (type SYMBOL))
   (slot message (type STRING)))

(deftemplate MAIN::interval                    ; the stability interval I_psi = [psi_min, psi_max]
   (slot lo (type NUMBER))
   (slot hi (type NUMBER))
   (slot initial-hi (type NUMBER))
   (slot best (type INTEGER) (default 0))      ; search id of f_h,opt so far (0: none)
   (slot steps (type INTEGER) (default 0))
   (slot status (type SYMBOL) (allowed-symbols searching converged) (default searching))
   (slot stop (type SYMBOL) (allowed-symbols none accuracy float-resolution step-cap) (default none)))

(deftemplate MAIN::optimum                     ; f_h,opt: the search whose mean force is the answer
   (slot search (type INTEGER)))

(deftemplate MAIN::internal-force              ; lambda_opt = N* f_h,opt
   (multislot lambda (type NUMBER)))

(deftemplate MAIN::torque-check              ; tau = D f of the planned force at every vertex against the limits
   (slot status (type SYMBOL) (allowed-symbols within exceeded unlimited))
   (slot message (type STRING)))

(deftemplate MAIN::verdict
   (slot status (type SYMBOL) (allowed-symbols success failure))
   (slot rule (type SYMBOL))
   (slot message (type STRING)))

(deftemplate MAIN::note                        ; a reason, stored as data, for --explain
   (slot rule (type SYMBOL))
   (slot search (type INTEGER) (default 0))    ; the search it speaks of (0: none)
   (slot message (type STRING)))

;;; General rule [Grasp parameter optimization] (section 5): map forward into contact space, enumerate the
;;; applicable grasp forces, search the most stable force, narrow the stability interval with the most
;;; secure force, map backward to lambda_opt, report.
(defrule MAIN::general-rule-grasp-parameter-optimisation
   ?g <- (goal (name optimal-internal-force) (status open))
   =>
   (modify ?g (status planned))
   (assert (note (rule general-rule-grasp-parameter-optimisation)
                 (message "General rule (grasp parameter optimisation): find one grasp force f_h,opt that compensates every manipulation force of the task area, stable (Rule 4) and secure (Rule 5), and map it back to lambda_opt = N* f_h,opt.")))
   (focus FORWARD APPLICABLE STABILITY INTERVAL BACKWARD REPORT))
