# One table over a multirun dir of landscapes (the prompt and alpha searches), best first
# (vlmrm_exp/analysis/landscape.py: summary): landscape_summary.csv + .md in this run's dir.
#   python -m vlmrm_exp task=landscape_summary task.multirun_dir=outputs/multirun/<date>/<time>
# Training sweeps have their own table: task=report.
name: landscape_summary
_target_: vlmrm_exp.analysis.landscape.summary
multirun_dir: null
# landscape.json (task=landscape jobs) or heatmap.json (task=heatmap jobs).
result_file: landscape.json
# peak_ratio is null when a model gives rewards <= 0; sort by peak_ratio_shifted for those.
sort_by: peak_ratio
progress_bar: false
