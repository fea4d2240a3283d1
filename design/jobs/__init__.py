"""Jobs that end in a report: the paper's main job and the study of any problem file."""
