"""Records: time histories and static tables, read from their raw formats into SI units,
validated, resampled onto a uniform time base, with provenance.

One reader per format (``csv_reader``, ``wpd``, ``asc``, ``mat``, ``static_table``); ``ingest``
chooses among them and writes the processed files; ``compat`` checks lateral records for
kinematic consistency.
"""
