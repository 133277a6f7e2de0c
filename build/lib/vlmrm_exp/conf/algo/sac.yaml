# Works with any reward, so the default for FetchReach with a reward model.
name: sac
_target_: stable_baselines3.SAC
action_spaces: [continuous]
policy: auto
kwargs: {}
