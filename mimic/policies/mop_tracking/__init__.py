"""Method 1 of thesis ch. 4: track the mop head in the human video, IK on the UR10e (the baseline)."""
