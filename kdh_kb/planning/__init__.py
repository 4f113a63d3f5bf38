"""The numbers of the rule-based planner (section 5): applicable grasp forces (Rule 1), Psi, Omega,
the per-vertex searches and the mean over the force area."""
