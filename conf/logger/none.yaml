# No experiment logger (metrics still go to the run folder's files).
