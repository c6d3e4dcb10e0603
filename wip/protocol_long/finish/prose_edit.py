"""docs/protocol.md "Longer scenes": the projection against the run's real time."""

from pathlib import Path

doc = Path("docs/protocol.md")
text = doc.read_text()
old = (
    "At 32x96 the runs of three replicates come to about 3.3 h on two cores (the fan-out: one job\n"
    "per replicate x strategy), the pre-training on top (the result's provenance line below gives\n"
    "the whole run's time); at 48x160 the runs alone come to 4.4 h before a larger "
    "pre-training, past the\n"
    "budget, so protocol_long runs at 32x96. Start it in the background and let it resume:\n"
)
new = (
    "By this projection the runs of three replicates at 32x96 come to about 3.3 h on two cores\n"
    "(the fan-out: one job per replicate x strategy), the pre-training on top; at 48x160 the runs\n"
    "alone come to 4.4 h before a larger pre-training, past the budget, so protocol_long runs at\n"
    "32x96. The projection fell short of the real run: it times the step alone on 40 frames,\n"
    "while the run's scenes also score held-out depth after each scene and write their outputs,\n"
    'and two jobs share the machine. The result\'s provenance line ("Longer scenes: 500 frames"\n'
    "under Results) gives the whole run's time, and its errors are in protocol.json with every\n"
    "scene's seconds per frame. Start it in the background and let it resume:\n"
)
assert text.count(old) == 1
doc.write_text(text.replace(old, new))
