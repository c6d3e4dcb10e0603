"""Running a deployment from a composed config: networks, loggers and trainers
(build), the pre-training stage (pretraining), config checks (validation), the stream itself
(adapt.run_adaptation) and the paper's protocol over many streams (protocol.run_protocol). The
CLI, the benchmarks and the soak script call it; it never imports the command line (cli/)."""
