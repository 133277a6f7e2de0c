# @package hydra
run:
  dir: outputs/runs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${hydra.job.override_dirname}
sweep:
  dir: outputs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
  subdir: ${hydra.job.num}_${hydra.job.override_dirname}
job:
  chdir: false
  config:
    override_dirname:
      kv_sep: "="
      item_sep: ","
      exclude_keys: [seed_dir]
job_logging:
  formatters:
    simple:
      format: "[%(asctime)s][%(name)s][%(levelname)s] %(message)s"
  root:
    level: INFO
callbacks:
  # An unwritable hydra.run.dir / hydra.sweep.dir: one line, exit 2 (vlmrm_exp/launchers.py).
  output_dir_check:
    _target_: vlmrm_exp.launchers.OutputDirCheck
