"""The motion-block stage: a parsed program on a machine -> the blocks that move -> runs -> key poses per run.

``segment``: ``motion_blocks`` (the moving blocks, columnar, with their rests, feed measures and path
tolerances), ``split_runs`` (one interpolated motion per run), ``run_keys`` (the ``interpolate.KeyPoses`` of a
run, the interpolators' input).  ``corners``: ``reduced_runs``, the runs of the smooth interpolators, not cut at
the rounded corners of tiny blocks within the path tolerance (``passable_corners``).

The stage sits above ``interpolate`` in the import order (it builds ``KeyPoses`` and takes arc tangents from
``interpolate.linear``); the feed-measure codes it writes (``MEASURE_XYZ``, ``MEASURE_ROTARY``) belong to the
``Path`` contract in ``interpolate.base``.  Import from the modules; this face re-exports nothing, so that
importing one module of the stage does not import the others.
"""
