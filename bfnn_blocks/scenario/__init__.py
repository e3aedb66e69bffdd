"""The Section IV scenario: the run (:mod:`.paper_run`), its figures of merit (:mod:`.metrics`), the figures
(:mod:`.plots`) and the FMU co-simulation variant (:mod:`.cosim`)."""
