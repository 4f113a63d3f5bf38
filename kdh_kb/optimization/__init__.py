"""Grasp force optimisation (section 6): the constraint system, one dispatch over the LP, SOCP,
Hooke-Jeeves and parallel search back-ends, results and verdicts."""
