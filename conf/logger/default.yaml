# SB3's logger outputs, written into the run dir (stdout stays concise: the progress bar).
formats: [csv, tensorboard]
