"""ProtoRes training: BVH import, datasets, effector sampling, losses, the trainer,
eval sets, metrics and the baselines the paper compares against.

Depends on the runtime package :mod:`protores` (rotations, skeleton, kinematics, model),
never the other way round.
"""
