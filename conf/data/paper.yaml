# The paper's budget: 2.56M problems per epoch (5 robots), batch 128 -> 20,000 steps per epoch.
defaults:
  - default
robots: [kuka, lwa4d, lwa4p, panda, ur10]
batch_size: 128
steps_per_epoch: 20000
val_per_robot: 200
test_per_robot: 400
val_batch_size: 100
num_workers: 4
