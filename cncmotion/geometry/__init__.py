"""Vectorized geometry kernels: quaternions (``quat``) and dual quaternions (``dualquat``)."""
