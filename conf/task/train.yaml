# Train an agent with the reward model, then evaluate it against the ground truth.
name: train
_target_: vlmrm_exp.run.train
# Save the trained model (model.zip) and observation-normalisation stats in the run dir.
save_model: true
# Write a training-curve point every this many timesteps.
curve_every: 1000
progress_bar: true
# Training callbacks (SB3), each built from its _target_ with these keyword arguments, called in
# this order; set one to null to turn it off (task.callbacks.hack_monitor=null), add your own as
# task.callbacks.<name>={_target_: ...}. One with state()/load_state() is checkpointed.
callbacks:
  # rm/* and gt/* metrics side by side, and the training curve (vlmrm_exp/learn/callbacks.py).
  metrics:
    _target_: vlmrm_exp.learn.callbacks.RewardMetrics
    curve_every: ${task.curve_every}
  # Online reward-hacking monitor (vlmrm_exp/learn/hack_monitor.py): logs hack/rm_gt_corr and
  # hack/alarm, warns once when the reward-model return keeps rising while success stays flat.
  hack_monitor:
    _target_: vlmrm_exp.learn.hack_monitor.HackMonitor
    check_every: 2000  # timesteps between checks
    window: 5000  # step rewards in the rolling rm/gt correlation
    episode_window: 100  # latest episodes behind each check's return and success rate
    patience: 3  # checks the rise must span
    min_rm_rise: 0.5  # in standard deviations of the episode returns
    max_success_gain: 0.05
    max_success: 0.8
# Checkpoints (vlmrm_exp/learn/checkpoint.py): <run_dir>/checkpoint.zip every this many
# timesteps (0: only at the end and on SIGTERM/SIGUSR1/preemption), written atomically.
# Running again with the same hydra.run.dir resumes from it.
checkpoint:
  every: 10000
  # auto: resume when the run dir has a checkpoint; never: refuse to touch a run dir that has one.
  resume: auto
  # Under SLURM, a run whose reward model is lost mid-run (exit 75, checkpoint saved) requeues its
  # job (scontrol requeue) while the job has been requeued fewer times than this (any cause).
  requeues: 3
# Evaluation episodes recorded to <run_dir>/videos/*.mp4 (model camera | overview); 0 disables.
video:
  n_episodes: 2
  fps: 25
