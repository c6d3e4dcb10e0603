"""Running a deployment from a composed config: networks, loggers and trainers
(build), the pre-training stage (pretraining), config checks (validation) and the stream
itself (adapt.run_adaptation). The CLI, the protocol runner, the benchmarks and the soak script
call it; it never imports continual_slam.cli."""
