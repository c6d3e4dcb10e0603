"""LightningModules: offline pre-training and online adaptation."""
