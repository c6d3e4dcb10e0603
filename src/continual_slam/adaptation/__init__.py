"""Online adaptation of one scene as plain code: the per-frame step (`scene.SceneAdaptation`)
and what it needs per frame (input guard, min-distance gate, fast path, adaptive update cycles,
asynchronous worker) with its options (`options.AdaptationOptions`). The batch job drives it
from a LightningModule (`continual_slam.lit.online`), a live session calls it directly."""
