"""Parameter sweeps (:func:`.run.sweep`) and their result table (:class:`.table.SweepTable`)."""
