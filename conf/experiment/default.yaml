# @package _global_
# The default: the base configs as they are, sized for a 2-core CPU (15-18 minutes): a 3 x 32
# EGNN CVAE (pinned anchors, pose term) on the UR10, 16 epochs of 1000 steps of 32 problems,
# fused AdamW with a cosine schedule. A wall-time guard stops it after 18 minutes.
trainer:
  max_time: "00:00:18:00"
