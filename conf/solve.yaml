# `python -m ggik.solve robot=panda pose=[x,y,z,qw,qx,qy,qz]`: sample IK solutions for one pose
# (or a file of poses) and print them. Every key can be overridden on the command line.
task_name: solve

ckpt: null          # a GGIK checkpoint (.ckpt); null: a model shipped with ggik, by name:
pretrained: null    # five_robots (null: the default) or any_arm (for arms neither model saw)
robot: panda        # a built-in name (ggik.list_robots()) or a path to a URDF file
base_link: null     # chain ends of a URDF (chosen automatically when unambiguous)
ee_link: null
pose: null          # [x, y, z, qw, qx, qy, qz]: goal of ee_link in base_link, metres
pose_file: null     # or many goals: .csv/.txt rows of 7 (or 16: row-major 4x4) numbers, or .npy
num_samples: 32     # samples drawn per goal (one batched model pass)
k: null             # keep the best k per goal (null: all num_samples)
refine: false       # polish each sample with Levenberg-Marquardt inside the joint limits
seeding: mixed      # refine=true: where samples start: mixed (a share from the model, the rest
                    # uniform in the limits, uniform fallback rounds) | learned | uniform
learned: null       # override the seeding's share of samples drawn from the model (0..1)
fallback_rounds: null  # override its rounds of uniform seeds for goals left unsolved
stop_at_k: true     # with k: a goal stops refining once it has k different solutions
distinct: null      # e.g. 0.1: put solutions >= 0.1 rad apart in joint space first (null: off)
batch_invariant: false  # true: a goal's samples bit for bit what it gets alone (slower);
                    # false: up to floating-point rounding
seed: 0             # sampling seed
device: auto        # auto | cpu | cuda | cuda:N
show: 5             # solutions printed per goal
out: null           # write every solution to a .csv or .npz file (relative: in the run dir)

hydra:
  run:
    dir: outputs/${task_name}/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${task_name}/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    name: ${task_name}   # the log file: <run dir>/solve.log
    chdir: false
