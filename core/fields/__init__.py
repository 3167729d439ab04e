"""Frame fields: the FrameField record and its JSON, ground truth, the curvature baseline, smoothing, matchings and singularities."""
