"""What training and evaluation measure, below both: statistics, the hacking metrics of final
offsets, and the plots of a run. The analysis tasks (vlmrm_exp/analysis/) build on them too."""
