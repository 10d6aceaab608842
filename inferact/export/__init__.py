"""Files other tools open: the scene as GLB, the simulated motion as BVH and the project's .npz."""
