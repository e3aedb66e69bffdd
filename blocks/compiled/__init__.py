"""The compiled paths: a diagram's fused step generated as C by CasADi, looped over steps (and over runs)
in C, compiled with the system compiler and cached on disk."""
