"""The motion-block stage: a parsed program on a machine -> the blocks that move -> runs -> key poses per run.

``segment``: ``motion_blocks`` (the moving blocks, columnar, with their rests, feed measures and path
tolerances), ``split_runs`` (one interpolated motion per run), ``run_keys`` (the ``interpolate.KeyPoses`` of a
run, the interpolators' input).  Import from the modules; this face re-exports nothing, so that importing one
module of the stage does not import the others.
"""
