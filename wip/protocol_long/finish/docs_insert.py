"""Insert protocol_long_section.md before '### Adaptive update cycles' in docs/protocol.md."""

from pathlib import Path

doc = Path("docs/protocol.md")
text = doc.read_text()
marker = "### Adaptive update cycles\n"
assert text.count(marker) == 1 and "results:protocol_long:aq" not in text
section = Path(__file__).with_name("protocol_long_section.md").read_text()
doc.write_text(text.replace(marker, section + marker))
