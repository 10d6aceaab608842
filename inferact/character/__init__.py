"""The 28-DoF humanoid: body table, generated MJCF, forward kinematics."""
