"""Training and evaluation data: the rolling-shutter simulator and dataset loaders.

Every dataset in rsfix yields *samples* as dicts of torch tensors (float32, RGB, [0, 1]):

- ``rs``: [2, 3, H, W] the two rolling-shutter frames (earlier, later), top-to-bottom scan.
- ``gs``: [3, H, W] the global-shutter target at the first scanline of the later frame.
- ``mask``: [1, H, W] 1 where the target is valid (Carla-RS masks; ones where unknown).
- optional ``flow``: [2, 2, H, W] ground-truth undistortion flows of both RS frames
  (pixel (x, y) of RS frame t goes to (x + flow[t, 0], y + flow[t, 1]) in the GS target),
  and ``flow_valid``: [2, 1, H, W] 1 where that surface point is visible in the target.
- ``meta``: dict of plain values (sequence name, frame index, gamma, motion kind).

Batches are made by ``torch.utils.data.default_collate``.
"""
