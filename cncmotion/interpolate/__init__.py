"""Interpolators: key poses of a run -> ``Path`` (see ``base``)."""
