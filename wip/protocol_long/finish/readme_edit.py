"""README's headline protocol table: protocol_32x96 -> protocol_long (whole-run time)."""

import re
from pathlib import Path

readme = Path("README.md")
text = readme.read_text()
old_intro = (
    "The committed replicated run (three replicates at 32x96), adaptation quality; "
    "the errors, RQ,\n"
    "the paired differences, Fig. 5 and 6 and what they show about the paper's claim are in\n"
    "docs/protocol.md:\n"
)
new_intro = (
    "The committed replicated run at today's defaults: `experiment=protocol_long` (three\n"
    "replicates at 32x96, 500-frame scenes of 226-299 m, so KITTI's 100 m and 200 m segments\n"
    "apply), run as parallel units by `python train.py -m experiment=protocol_long\n"
    "hydra/launcher=joblib hydra.launcher.n_jobs=2`; adaptation quality (the caption gives the\n"
    "whole run's time). The errors, RQ, the paired differences, Fig. 5 and 6, the 100-frame run\n"
    "beside it and what they show about the paper's claim are in docs/protocol.md:\n"
)
assert text.count(old_intro) == 1
text = text.replace(old_intro, new_intro)
block = re.compile(
    r"<!-- results:protocol_32x96:aq begin -->.*?<!-- results:protocol_32x96:aq end -->", re.S
)
assert len(block.findall(text)) == 1
text = block.sub(
    "<!-- results:protocol_long:aq begin -->\n<!-- results:protocol_long:aq end -->", text
)
readme.write_text(text)
