# Run directories; relative to the directory you start from (ggik never changes directory).
run:
  dir: outputs/${task_name}/${now:%Y-%m-%d}/${now:%H-%M-%S}
sweep:
  dir: multirun/${task_name}/${now:%Y-%m-%d}/${now:%H-%M-%S}
  subdir: ${hydra.job.num}-${model.arch}
job:
  name: ${task_name}   # the log file: <run dir>/train.log
  chdir: false
