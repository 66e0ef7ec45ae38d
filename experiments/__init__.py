"""In-process engine, run records, sweeps and statistics."""
