# @package _global_
# The default: the base configs as they are, sized for a 2-core CPU (16-19 minutes): a 3 x 32
# EGNN CVAE (pinned anchors, pose term, one mixture component per graph, two weight-shared
# decoder passes) on the UR10, 10 epochs of 1000 steps of 32 problems, fused AdamW with a cosine
# schedule. A wall-time guard stops it after 19.5 minutes (the whole command stays within 20).
trainer:
  max_time: "00:00:19:30"
