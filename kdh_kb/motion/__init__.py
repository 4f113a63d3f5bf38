"""Motion (section 3): rolling fingertips, FREE / GUARDED / COMPLIANT moves, events."""
