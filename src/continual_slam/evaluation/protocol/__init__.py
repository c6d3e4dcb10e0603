"""The evaluation protocol of the paper: AQ / RQ streams, their runs, Tables 3-6, Fig. 5 and 6.

plan: streams and the prefix-sharing runs; replicates: which scene instances and seed each
replicate uses; measure: errors of a deployed scene; report: tables (mean ± std over replicates,
intervals, paired differences); figures: plots; publish: experiment loggers; runner:
run_protocol, which ties them together; render: the docs' generated results blocks.
"""
