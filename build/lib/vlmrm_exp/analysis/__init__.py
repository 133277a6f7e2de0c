"""Analysis of what agents learned: hacking metrics, plots, reports."""
