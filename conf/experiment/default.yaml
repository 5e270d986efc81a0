# @package _global_
# The default: the base configs as they are, sized for a 2-core CPU (about 15 minutes): a
# 3 x 32 EGNN CVAE on the UR10, 12 epochs of 1000 steps of 32 problems, AdamW with a cosine
# schedule. A wall-time guard stops it after 18 minutes on a busy machine.
trainer:
  max_time: "00:00:18:00"
