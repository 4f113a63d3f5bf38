"""``kdh-plan bench``: the runner and one case per module, each against a baseline measured in the same run."""
