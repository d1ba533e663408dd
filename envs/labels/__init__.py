"""Oracle labels for the learners: the label cache and the local and Ray executors."""
