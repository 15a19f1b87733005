"""Computer vision for the mopping pipeline: video I/O, blue-sheet sync, perspective warp, tracking, optical flow."""
