"""Studies: Monte Carlo over scenarios x departures x seeds x human-driver models x runs.

``spec`` reads a study file and enumerates its trips, ``engines`` runs them
(local worker processes or Ray tasks), ``trip`` turns one trip into a result
row, ``results`` keeps the rows on disk (parquet + CSV, resumable),
``summary`` pairs them against the baseline with 95 % intervals, ``plots``
draws them and ``runner`` ties these together for ``ecotai study``. A study
sits above ``ecotai.compare``: a trip never knows which engine runs it.
"""
