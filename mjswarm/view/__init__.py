"""The live view (``mjswarm view``): MuJoCo's interactive viewer stepping a run, with overlays."""
