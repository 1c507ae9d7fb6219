"""The budgeted multi-step benchmark: set generation, ground-truth judges, evaluation, statistics."""
