"""The ``ecotai`` command line (click). Parses, loads, prints; holds no logic."""
