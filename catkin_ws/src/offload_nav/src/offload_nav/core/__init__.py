"""Shared by every subsystem, importing nothing else of the package: parameters and paths, the grid,
poses and quaternions, scan conventions, map files, atomic file IO, the policy interface and the
episode runner."""
