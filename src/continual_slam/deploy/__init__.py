"""Running deployments. From Python objects: `stream.Deployment` and `stream.run_stream` (the
stream of scenes, resumable) writing through `outputs.RunWriter`. From a composed config (what
`python train.py` does): `adapt.run_adaptation` builds those objects (`build`, the typed schemas
in `config_schema`, the pre-training stage in `pretraining`, checks in `validation`) and
`protocol.run_protocol` runs the paper's protocol over many streams. The command line (cli/)
calls it; it never imports the command line. (This package's __init__ imports nothing: Hydra's
plugin scan imports `config_schema`, which must stay light.)"""
