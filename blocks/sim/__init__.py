"""The interpreted engine: the generated evaluator, the recorder, and the fixed-step and adaptive drivers
that share :class:`.run.Run`."""
