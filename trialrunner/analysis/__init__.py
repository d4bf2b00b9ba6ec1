"""Analysis from recordings only: calibration fits, per-attempt summaries, figures, exports.

Everything reported here is recomputed from the MCAP files and session manifests, so
anyone holding the files can check it.
"""
