"""The learned method: the network (PointNet + SpiralNet + per-face frames), its spirals, and inference on a mesh."""
