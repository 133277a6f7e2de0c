# How the reward model's scores become training rewards (vlmrm_exp/rewards/scoring.py reads this
# node once): query cadence and the composers around the model. The rm node holds only the model.

# Query the model only every k-th step of each env (1 = every step); the first and the
# terminal step of each episode are always scored.
every_k: 1
# Reward between queries: hold (repeat the last score), extrapolate (linear, from the env's
# last two scores: known at once, nothing waits), or
# interpolate (linear between the two scores around the step, the study's proposal, Section 5.2:
# an on-policy rollout's rewards are corrected before it trains; an off-policy learner's transitions
# wait every_k - 1 steps before they enter the replay buffer, corrected; HER is refused, every_k > 1).
fill: hold
# Multi-view ensemble (vlmrm_exp/rewards/ensemble.py): score each state from these cameras (names
# of the env's views, env.views, e.g. [front,side], where fixed is env.default_camera; or explicit
# {name: {azimuth, elevation, distance}}) and combine the scores by `combine`; null = off, score
# the run camera's view.
views: null
# How the scores of the views, or of the members of rm=ensemble, combine into one reward
# (vlmrm_exp/rewards/combine.py): mean, min (the worst case), or mean_minus_std (mean - std_weight
# x std over the scores, an uncertainty-weighted objective after Coste et al., ICLR 2024).
combine: mean
# lambda of combine=mean_minus_std.
std_weight: 1.0
# Disagreement penalty: subtract penalty x std (over the views or members) from the combined reward,
# whatever the rule; its share of the reward is logged (rm/view_penalty_share, rm/member_penalty_share).
# 0 = off; needs scoring.views or rm=ensemble.
penalty: 0.0
# Standardise each member of rm=ensemble by its running mean and std before combining, so members
# on different scales weigh alike (the statistics are checkpointed; the reward then depends on the
# scores before it, so no cache or table holds it).
standardize: false
# Ground-truth verification mix: (1 - gt_mix) * rm + gt_mix * gt_scale * (success - 1), the
# success check read from the state (the env's own env.success criterion; FetchReach: distance <
# env.success.threshold); 0 = off, 1 = sparse ground truth.
gt_mix: 0.0
gt_scale: 1.0
# Exact frame cache (keyed by the frame's bytes) of this many entries in front of the model; 0 = off.
# Exact only for models whose reward depends on the frame alone (CLIP); hit rate logged as rm/cache_hit_rate.
cache_size: 0
# Discrete envs (taxi, minigrid): score every reachable state once, store the table on disk, train
# with look-ups (no rendering, no model calls while training).
precompute: false
# Where the tables live (absolute, or relative to the directory the run starts from, like Hydra's
# run dirs); null = outputs/reward_tables.
table_dir: null
