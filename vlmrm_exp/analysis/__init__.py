"""The analysis tasks (task=probe, landscape, heatmap, robustness, report, few_shot_preview) and `make figures`."""
