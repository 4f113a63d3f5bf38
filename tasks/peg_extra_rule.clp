;;; A task's own rule (open knowledge base, see tasks/peg_extra_rule.yaml): a stability reserve.
;;; Loaded after the built-in rules/*.clp, so it can use their templates (MAIN exports them) and add
;;; rules to their modules.  BACKWARD runs after the interval search and before REPORT, so a failure
;;; verdict asserted here stands and REPORT does not declare success.
(defglobal MAIN ?*minimum-stability-reserve* = 500.0)   ; mN, task-specific (in MAIN: every module imports it)

(defrule BACKWARD::task-minimum-stability-reserve-kept
   (optimum (search ?s))
   (range-result (search ?s) (psi ?p&:(>= ?p ?*minimum-stability-reserve*)))
   =>
   (assert (note (rule task-minimum-stability-reserve)
                 (message (str-cat "Task rule (peg_extra_rule.clp): the planned grip keeps Psi = " ?p
                                   " >= " ?*minimum-stability-reserve* " mN at every vertex.")))))

(defrule BACKWARD::task-minimum-stability-reserve-broken
   (optimum (search ?s))
   (range-result (search ?s) (psi ?p&:(< ?p ?*minimum-stability-reserve*)) (worst-vertex ?k) (contact ?c)
                 (constraint ?what))
   =>
   (assert (verdict (status failure) (rule task-minimum-stability-reserve)
                    (message (str-cat "Task rule (peg_extra_rule.clp): Psi = " ?p " < " ?*minimum-stability-reserve*
                                      " mN at vertex " ?k ", contact " ?c " (" ?what ")")))))
