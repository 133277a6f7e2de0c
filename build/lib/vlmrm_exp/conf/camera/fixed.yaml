# The env's own default view (FetchReach: distance 2.5, azimuth 132, elevation -14).
# The only camera option for envs without MuJoCo.
name: fixed
mode: static
