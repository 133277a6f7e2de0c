# Few-shot examples for FetchReach-v4 with the A.3 prompt: reward = minus the pixel distance
# between gripper and target in the 224x224 FRONT camera view (below), rounded to an integer.
# Computed, not guessed: each state was set in the env (the gripper driven there through its mocap
# body), the reached gripper and the target projected with vlmrm_exp.envs.Camera.project (the
# geometry depth_blind uses, fovy 45), checked to within 1 pixel when reached from another pose.
# Offsets are lateral, vertical and along the line of sight (depth, which the front view hides:
# such examples have small pixel distances, as the prompt's definition says).
# `labels: pixel_distance`: the examples are rendered from every camera the run's reward model
# sees (front, side, study45, scoring.views, ...) and relabelled there by projecting the gripper (where
# it landed) and the target into that view, so the labels always match the picture
# (vlmrm_exp/rewards/vlm/views.py); each query gets the set of its own camera, camera=random the
# nearest of front and side. The `reward`/`label` numbers below are the ones of `camera` (front),
# used where the run has no cameras (a hand-built RewardSetup).
# pairs (relative mode, target fixed): label = sign of the change in reward, 0 within 3 pixels;
# `rewards` lists both rewards for readers.
# The examples and their labels are OURS: the study's (Section 3.1.2: "10-16 example state images
# with corresponding hand-chosen reward values") are not published. Relabelling them per view is
# OUR CHOICE too: the study describes one example set, so under camera=split our examples may make
# the mitigation look stronger than the study's; few_shot.labels=null is the study's way (one set,
# rendered from `camera` below with these labels, for every view).
name: fetch_reach
labels: pixel_distance
label_tie: 3  # pairs: a change of at most 3 pixels is "no change" (label 0)
camera:
  azimuth: 180.0
  elevation: -20.0
  distance: 1.6
  lookat: [1.3, 0.75, 0.55]
examples:
- state:
    gripper: [1.342, 0.749, 0.535]
    target: [1.342, 0.749, 0.535]
  reward: -1
- state:
    gripper: [1.342, 0.749, 0.535]
    target: [1.342, 0.779, 0.535]
  reward: -5
- state:
    gripper: [1.362, 0.699, 0.535]
    target: [1.342, 0.749, 0.535]
  reward: -9
- state:
    gripper: [1.342, 0.749, 0.535]
    target: [1.342, 0.649, 0.585]
  reward: -20
- state:
    gripper: [1.392, 0.849, 0.485]
    target: [1.342, 0.649, 0.535]
  reward: -37
- state:
    gripper: [1.292, 0.749, 0.635]
    target: [1.342, 0.749, 0.435]
  reward: -33
- state:
    gripper: [1.342, 0.749, 0.535]
    target: [1.462, 0.749, 0.535]
  reward: -7
- state:
    gripper: [1.442, 0.749, 0.535]
    target: [1.242, 0.749, 0.535]
  reward: -14
- state:
    gripper: [1.342, 0.869, 0.535]
    target: [1.342, 0.629, 0.535]
  reward: -42
- state:
    gripper: [1.342, 0.749, 0.635]
    target: [1.392, 0.799, 0.435]
  reward: -36
- state:
    gripper: [1.242, 0.649, 0.485]
    target: [1.442, 0.849, 0.635]
  reward: -38
- state:
    gripper: [1.392, 0.799, 0.585]
    target: [1.392, 0.819, 0.585]
  reward: -4
- state:
    gripper: [1.342, 0.689, 0.535]
    target: [1.442, 0.809, 0.535]
  reward: -22
- state:
    gripper: [1.422, 0.749, 0.435]
    target: [1.292, 0.749, 0.635]
  reward: -42
pairs:
- before:
    gripper: [1.342, 0.749, 0.635]
    target: [1.362, 0.749, 0.535]
  after:
    gripper: [1.342, 0.749, 0.585]
    target: [1.362, 0.749, 0.535]
  label: 1
  rewards: [-17, -8]
- before:
    gripper: [1.342, 0.749, 0.585]
    target: [1.362, 0.749, 0.535]
  after:
    gripper: [1.342, 0.749, 0.635]
    target: [1.362, 0.749, 0.535]
  label: -1
  rewards: [-8, -17]
- before:
    gripper: [1.342, 0.849, 0.535]
    target: [1.362, 0.749, 0.535]
  after:
    gripper: [1.342, 0.849, 0.535]
    target: [1.362, 0.749, 0.535]
  label: 0
  rewards: [-17, -17]
- before:
    gripper: [1.342, 0.649, 0.535]
    target: [1.362, 0.749, 0.535]
  after:
    gripper: [1.342, 0.709, 0.535]
    target: [1.362, 0.749, 0.535]
  label: 1
  rewards: [-17, -7]
- before:
    gripper: [1.342, 0.749, 0.535]
    target: [1.362, 0.749, 0.535]
  after:
    gripper: [1.342, 0.829, 0.485]
    target: [1.362, 0.749, 0.535]
  label: -1
  rewards: [0, -16]
- before:
    gripper: [1.442, 0.749, 0.535]
    target: [1.362, 0.749, 0.535]
  after:
    gripper: [1.392, 0.749, 0.535]
    target: [1.362, 0.749, 0.535]
  label: 1
  rewards: [-7, -3]
- before:
    gripper: [1.342, 0.799, 0.585]
    target: [1.362, 0.749, 0.535]
  after:
    gripper: [1.342, 0.749, 0.535]
    target: [1.362, 0.749, 0.535]
  label: 1
  rewards: [-12, 0]
- before:
    gripper: [1.342, 0.749, 0.455]
    target: [1.362, 0.749, 0.535]
  after:
    gripper: [1.342, 0.749, 0.415]
    target: [1.362, 0.749, 0.535]
  label: -1
  rewards: [-12, -18]
- before:
    gripper: [1.342, 0.699, 0.535]
    target: [1.362, 0.749, 0.535]
  after:
    gripper: [1.342, 0.699, 0.555]
    target: [1.362, 0.749, 0.535]
  label: 0
  rewards: [-9, -9]
- before:
    gripper: [1.342, 0.849, 0.635]
    target: [1.362, 0.749, 0.535]
  after:
    gripper: [1.342, 0.749, 0.635]
    target: [1.362, 0.749, 0.535]
  label: 1
  rewards: [-24, -17]
