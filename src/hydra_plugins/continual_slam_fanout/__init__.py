"""Hydra's sweeper `protocol_units`: a protocol fanned out over the configured launcher's jobs
(Hydra instantiates plugins only from the hydra_plugins namespace)."""
