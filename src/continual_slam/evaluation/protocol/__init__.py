"""The evaluation protocol of the paper: AQ / RQ streams, their runs, Tables 2-5, Fig. 5 and 6.

result: protocol.json's type (ProtocolResult); plan: streams and the prefix-sharing runs;
replicates: which scene instances and seed each replicate uses; measure: errors of a deployed
scene; forgetting: the held-out depth's accuracy matrix of the longest stream, assembled over its
runs, with BWT / FWT; report: tables (mean ± std over replicates, intervals, paired differences);
figures: plots; publish: experiment loggers; render: the docs' generated results blocks. The
runner that deploys the streams and ties them together is
`continual_slam.deploy.protocol.run_protocol` (a layer above evaluation).
"""
