"""The main job (`make demo`), node parameter files and launch files for the whole Watschel pipeline."""
