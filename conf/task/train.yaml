# Train an agent with the reward model, then evaluate it against the ground truth.
name: train
_target_: vlmrm_exp.run.train
# Save the trained model (model.zip) and observation-normalisation stats in the run dir.
save_model: true
# Write a training-curve point every this many timesteps.
curve_every: 1000
progress_bar: true
