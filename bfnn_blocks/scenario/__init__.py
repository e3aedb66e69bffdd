"""The Section IV scenario: the run and its metrics (:mod:`.run`), the figures (:mod:`.plots`) and the
FMU co-simulation variant (:mod:`.cosim`)."""
